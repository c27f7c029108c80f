quadvis_add_test(bvh_test bvh_test.cpp)
quadvis_add_test(bvh_oracle_test bvh_oracle_test.cpp LABELS slow)
quadvis_add_test(bvh_file_test bvh_file_test.cpp)
quadvis_add_test(qbvh_kernel_test qbvh_kernel_test.cpp)
