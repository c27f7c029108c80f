# Distributed runs: `mpirun -n 2|3 quadvis …` against the same command in one process, byte for
# byte (tools/quadvis/distributed.hpp). Needs Open MPI (libopenmpi-dev, openmpi-bin; .ci/run
# installs them); without it the tool is built for one process and there is nothing to test.
set(MPI_CXX_SKIP_MPICXX ON)
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_executable(mpi_test mpi_test.cpp)
  target_link_libraries(mpi_test PRIVATE quadvis_test_support quadvis_warnings quadvis_opt)
  target_compile_definitions(mpi_test PRIVATE QUADVIS_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(mpi_test quadvis)
  # Label slow: the sanitizer build skips them (Open MPI's own allocations at exit would count as
  # leaks there). One mpirun at a time: its daemons and ranks on 2 cores only slow each other down.
  gtest_discover_tests(mpi_test PROPERTIES LABELS "slow;mpi" RESOURCE_LOCK mpirun DISCOVERY_TIMEOUT 60)
else()
  message(STATUS "tests/mpi: MPI not found; the distributed-run tests are not built")
endif()
