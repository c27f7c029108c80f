# CSV tables, line of sight and visibility from viewpoints (issue 5).
quadvis_add_test(csv_test csv_test.cpp)
quadvis_add_test(los_test los_test.cpp)
quadvis_add_test(visibility_test visibility_test.cpp)
# Every segment against the brute-force oracle: ~10^6 segments, a few seconds.
quadvis_add_test(los_oracle_test los_oracle_test.cpp LABELS slow)
