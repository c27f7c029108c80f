quadvis_add_test(bvh_test bvh_test.cpp)
quadvis_add_test(bvh_oracle_test bvh_oracle_test.cpp LABELS slow)
quadvis_add_test(bvh_file_test bvh_file_test.cpp)
quadvis_add_test(qbvh_kernel_test qbvh_kernel_test.cpp)
quadvis_add_test(qbvh_packet_test qbvh_packet_test.cpp)
quadvis_add_test(builder_test builder_test.cpp)
quadvis_add_test(traversal_counts_test traversal_counts_test.cpp)
quadvis_add_test(widen_test widen_test.cpp)
# No AVX code outside the AVX2 path: the -mavx2 object's weak symbols are all of its own tag.
add_test(NAME Avx2Kernels.ShareNoSymbolWithTheOtherPaths
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/avx2_symbols.sh ${CMAKE_NM} "$<TARGET_OBJECTS:quadvis_core>"
         COMMAND_EXPAND_LISTS)
set_tests_properties(Avx2Kernels.ShareNoSymbolWithTheOtherPaths PROPERTIES LABELS fast)
