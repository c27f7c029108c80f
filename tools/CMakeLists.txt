# The quadvis command-line tool: main.cpp plus one cmd_<name>.cpp per subcommand.
file(GLOB QUADVIS_CLI_SOURCES CONFIGURE_DEPENDS quadvis/*.cpp)
add_executable(quadvis ${QUADVIS_CLI_SOURCES})
target_link_libraries(quadvis PRIVATE quadvis::quadvis CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json quadvis_warnings quadvis_opt)
install(TARGETS quadvis RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Open MPI (Debian libopenmpi-dev): `mpirun -n R quadvis ao|los|visibility` splits a job over R
# processes (tools/quadvis/distributed.hpp). Without it the tool is built for one process.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only: MPI's C++ bindings are deprecated
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND)
  target_link_libraries(quadvis PRIVATE MPI::MPI_CXX)
  target_compile_definitions(quadvis PRIVATE QUADVIS_HAVE_MPI)
  message(STATUS "quadvis: MPI ${MPI_CXX_VERSION} found; distributed runs enabled")
else()
  message(STATUS "quadvis: MPI not found (apt-get install libopenmpi-dev openmpi-bin); one process only")
endif()

# Intel Embree 3, for `quadvis bench` only (an adapter under tools/bench, not in the library).
if(QUADVIS_WITH_EMBREE)
  find_package(embree 3 QUIET)
endif()
if(embree_FOUND)
  target_sources(quadvis PRIVATE bench/embree_tracer.cpp)
  target_link_libraries(quadvis PRIVATE embree)
  target_compile_definitions(quadvis PRIVATE QUADVIS_HAVE_EMBREE)
  message(STATUS "quadvis bench: Embree ${embree_VERSION} found")
else()
  message(STATUS "quadvis bench: Embree 3 not found (apt-get install libembree-dev); its backend is skipped")
endif()

# Generator of the analytic scenes shipped in data/ (see data/README.md).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/generate_scenes.cpp)
  add_executable(quadvis_generate_scenes generate_scenes.cpp)
  target_link_libraries(quadvis_generate_scenes PRIVATE quadvis::quadvis quadvis_warnings quadvis_opt)
endif()

# quadvis_subdivide: the scaling runs' meshes (README, "Scaling"), 4^K times a real scan.
add_executable(quadvis_subdivide subdivide.cpp)
target_link_libraries(quadvis_subdivide PRIVATE quadvis::quadvis CLI11::CLI11 fmt::fmt quadvis_warnings quadvis_opt)
