cmake_minimum_required(VERSION 3.25)
project(quadvis VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(QUADVIS_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(QUADVIS_WITH_EMBREE "Build the Embree adapter for `quadvis bench` when Embree 3 is found" ON)

# Warning and optimisation flags as INTERFACE targets (as pbrt does).
add_library(quadvis_warnings INTERFACE)
target_compile_options(quadvis_warnings INTERFACE -Wall -Wextra -Wpedantic)
add_library(quadvis_opt INTERFACE)
# Baseline ISA x86-64-v2 (SSE4.1/4.2, POPCNT); never -march=native by default.
# -ffp-contract=off: the watertight triangle test relies on edge functions being computed
# identically for the two triangles sharing an edge; a fused multiply-add would break that.
target_compile_options(quadvis_opt INTERFACE -march=x86-64-v2 -ffp-contract=off)

find_package(TBB REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel IOXML)
find_package(CGAL REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_subdirectory(lib)
add_subdirectory(tools)

if(QUADVIS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
