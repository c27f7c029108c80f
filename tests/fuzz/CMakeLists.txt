# Fuzzing the input paths: read_csv, read_mesh (one target per format), read_vtp, load_qbvh.
#
# - fuzz_replay_test (every build, any compiler): each target's body over its committed seed
#   corpus (corpus/<target>/) and the inputs that once failed (regressions/<target>/).
# - fuzz_<target> (only with -DQUADVIS_FUZZ=ON and clang): libFuzzer binaries. Configure a build
#   of their own with the `fuzz` preset (CMakePresets.json), which instruments the whole library
#   (-fsanitize=address,undefined,fuzzer-no-link); README "Fuzzing" says how to run them.
quadvis_add_test(fuzz_replay_test replay_test.cpp fuzz_targets.cpp)
target_compile_definitions(fuzz_replay_test PRIVATE QUADVIS_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

option(QUADVIS_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
if(NOT QUADVIS_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "QUADVIS_FUZZ needs clang (libFuzzer): configure with CXX=clang++ or the `fuzz` preset")
endif()
if(NOT CMAKE_CXX_FLAGS MATCHES "fuzzer-no-link")
  message(WARNING "QUADVIS_FUZZ: CMAKE_CXX_FLAGS has no -fsanitize=fuzzer-no-link, so the library is not "
                  "coverage-instrumented and fuzzing is blind; use the `fuzz` preset")
endif()

set(QUADVIS_FUZZ_TARGETS csv mesh_obj mesh_off mesh_ply mesh_stl mesh_om vtp qbvh)
add_library(quadvis_fuzz_bodies OBJECT fuzz_targets.cpp)
target_include_directories(quadvis_fuzz_bodies PRIVATE ${CMAKE_SOURCE_DIR}/lib/src)  # the qbvh body's XxHash64
target_compile_options(quadvis_fuzz_bodies PRIVATE -fsanitize=fuzzer-no-link,address,undefined)
target_link_libraries(quadvis_fuzz_bodies PRIVATE quadvis::quadvis quadvis_warnings quadvis_opt)
add_custom_target(fuzz_targets)
foreach(target IN LISTS QUADVIS_FUZZ_TARGETS)
  add_executable(fuzz_${target} fuzz_main.cpp $<TARGET_OBJECTS:quadvis_fuzz_bodies>)
  target_compile_definitions(fuzz_${target} PRIVATE QUADVIS_FUZZ_TARGET=${target})
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${target} PRIVATE quadvis::quadvis quadvis_warnings quadvis_opt)
  add_dependencies(fuzz_targets fuzz_${target})
endforeach()
