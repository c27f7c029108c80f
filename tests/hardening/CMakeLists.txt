# Limits and faults below the command line: mesh sizes beyond the BVH's index range, huge and
# tiny coordinates, and the temporary files of atomic writes (leftovers, interrupts).
quadvis_add_test(hardening_test limits_test.cpp scale_test.cpp atomic_file_test.cpp fuzz_findings_test.cpp)
