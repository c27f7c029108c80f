# Many threads on one shared tree, as a library user would: std::threads and TBB tasks querying
# one Qbvh and one Bvh2 at once, concurrent AO runs, imports and atomic writes. Meant for the
# `tsan` preset (ThreadSanitizer; tsan.supp beside this file), and run in every build.
quadvis_add_test(concurrency_test concurrent_queries_test.cpp)
