# The library, in three layers with their own dependencies:
#   quadvis_core  geometry, simd, bvh, query — TBB only; no OpenMesh, CGAL or VTK header
#   quadvis_io    OpenMesh import/export, VTK writer, CSV, atomic files, PNG (libpng)
#   quadvis_check CGAL AABB_tree tracer and disagreement classifier
# quadvis::quadvis links all three (target quadvis_all; the binary is the target quadvis).
file(GLOB QUADVIS_CORE_SOURCES CONFIGURE_DEPENDS
  src/*.cpp src/geometry/*.cpp src/simd/*.cpp src/bvh/*.cpp src/query/*.cpp)
file(GLOB QUADVIS_IO_SOURCES CONFIGURE_DEPENDS src/io/*.cpp)
file(GLOB QUADVIS_CHECK_SOURCES CONFIGURE_DEPENDS src/check/*.cpp)

configure_file(src/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/quadvis/version.hpp @ONLY)

add_library(quadvis_core STATIC ${QUADVIS_CORE_SOURCES})
# The AVX2 packet kernels: their own flags, run only where the CPU has AVX2 (simd/isa.cpp).
# -mavx2 adds no FMA, and the target's -ffp-contract=off still applies (the file checks __FMA__).
set_source_files_properties(src/bvh/kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)
target_include_directories(quadvis_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>
         $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(quadvis_core PUBLIC TBB::tbb PRIVATE $<BUILD_INTERFACE:quadvis_warnings> $<BUILD_INTERFACE:quadvis_opt>)

add_library(quadvis_io STATIC ${QUADVIS_IO_SOURCES})
target_include_directories(quadvis_io PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(quadvis_io PUBLIC quadvis_core
  PRIVATE OpenMeshCore ${VTK_LIBRARIES} PNG::PNG $<BUILD_INTERFACE:quadvis_warnings> $<BUILD_INTERFACE:quadvis_opt>)

add_library(quadvis_check STATIC ${QUADVIS_CHECK_SOURCES})
target_include_directories(quadvis_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(quadvis_check PUBLIC quadvis_core
  PRIVATE CGAL::CGAL $<BUILD_INTERFACE:quadvis_warnings> $<BUILD_INTERFACE:quadvis_opt>)

add_library(quadvis_all INTERFACE)
target_link_libraries(quadvis_all INTERFACE quadvis_core quadvis_io quadvis_check)
set_target_properties(quadvis_all PROPERTIES EXPORT_NAME quadvis)
add_library(quadvis::quadvis ALIAS quadvis_all)

# Installable package: find_package(quadvis) then link quadvis::quadvis.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(DIRECTORY include/quadvis ${CMAKE_CURRENT_BINARY_DIR}/generated/quadvis
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS quadvis_all quadvis_core quadvis_io quadvis_check EXPORT quadvisTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT quadvisTargets NAMESPACE quadvis:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadvis)
configure_package_config_file(quadvisConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/quadvisConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadvis)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/quadvisConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/quadvisConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/quadvisConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/quadvis)
