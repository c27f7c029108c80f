find_package(GTest REQUIRED)
include(GoogleTest)

# Real meshes from Debian's libcgal-demo, extracted at configure time into the build tree
# (tools/extract_cgal_demo_meshes.sh). Tests that need them skip with a message when the
# package is absent; .ci/run installs it, so CI always runs them.
set(QUADVIS_REAL_MESH_DIR ${CMAKE_BINARY_DIR}/real-meshes)
execute_process(COMMAND ${CMAKE_SOURCE_DIR}/tools/extract_cgal_demo_meshes.sh ${QUADVIS_REAL_MESH_DIR}
                RESULT_VARIABLE _extract_rc OUTPUT_QUIET)

# Shared test support: scene generators' helpers, brute-force oracle, real-mesh lookup.
file(GLOB QUADVIS_TEST_SUPPORT_SOURCES CONFIGURE_DEPENDS support/*.cpp)
add_library(quadvis_test_support STATIC ${QUADVIS_TEST_SUPPORT_SOURCES})
target_include_directories(quadvis_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/lib/src)
target_compile_definitions(quadvis_test_support PUBLIC
  QUADVIS_REAL_MESH_DIR="${QUADVIS_REAL_MESH_DIR}"
  QUADVIS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  QUADVIS_BINARY="$<TARGET_FILE:quadvis>")
target_link_libraries(quadvis_test_support PUBLIC quadvis::quadvis GTest::gtest GTest::gtest_main
  PRIVATE quadvis_warnings quadvis_opt)

# quadvis_add_test(NAME source... [LABELS fast|slow])
function(quadvis_add_test name)
  cmake_parse_arguments(ARG "" "" "LABELS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE quadvis_test_support quadvis_warnings quadvis_opt)
  if(NOT ARG_LABELS)
    set(ARG_LABELS fast)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

file(GLOB _test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS _test_dirs)
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
