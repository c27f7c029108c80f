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
find_package(PNG REQUIRED)  # `quadvis render` writes PNG through libpng (lib/src/io/png_writer.cpp)

# ParaView, for the end-to-end test that opens our outputs in it (tests/paraview): pvbatch and
# xvfb-run from Debian's paraview and xvfb packages, and python3-paraview unpacked beside
# python3-vtk9 (they conflict as packages; see tools/install_deps.sh).
option(QUADVIS_REQUIRE_PARAVIEW "Fail configuring when ParaView (pvbatch, xvfb-run, python3-paraview) is missing" OFF)
set(QUADVIS_PARAVIEW_PYTHON_DIR /opt/quadvis/python3-paraview CACHE PATH
    "Where tools/install_deps.sh unpacked python3-paraview")
find_program(QUADVIS_PVBATCH pvbatch)
find_program(QUADVIS_XVFB_RUN xvfb-run)
set(QUADVIS_PARAVIEW_PYTHONPATH "")
if(EXISTS ${QUADVIS_PARAVIEW_PYTHON_DIR}/usr/lib/python3/dist-packages/paraview/simple.py)
  set(QUADVIS_PARAVIEW_PYTHONPATH ${QUADVIS_PARAVIEW_PYTHON_DIR}/usr/lib/python3/dist-packages)
  set(_paraview_python_found TRUE)
elseif(EXISTS /usr/lib/python3/dist-packages/paraview/simple.py)  # python3-paraview installed
  set(_paraview_python_found TRUE)
else()
  set(_paraview_python_found FALSE)
endif()
if(QUADVIS_PVBATCH AND QUADVIS_XVFB_RUN AND _paraview_python_found)
  set(QUADVIS_HAVE_PARAVIEW TRUE)
  message(STATUS "ParaView test: ${QUADVIS_PVBATCH} under ${QUADVIS_XVFB_RUN}, modules from ${QUADVIS_PARAVIEW_PYTHON_DIR}")
else()
  set(QUADVIS_HAVE_PARAVIEW FALSE)
  set(_paraview_note "ParaView test not registered: needs pvbatch (${QUADVIS_PVBATCH}), xvfb-run (${QUADVIS_XVFB_RUN}) and python3-paraview unpacked in QUADVIS_PARAVIEW_PYTHON_DIR=${QUADVIS_PARAVIEW_PYTHON_DIR} (tools/install_deps.sh does all three)")
  if(QUADVIS_REQUIRE_PARAVIEW)
    message(FATAL_ERROR "QUADVIS_REQUIRE_PARAVIEW: ${_paraview_note}")
  endif()
  message(STATUS "${_paraview_note}")
endif()

add_subdirectory(lib)
add_subdirectory(tools)

if(QUADVIS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
