quadvis_add_test(ao_test ao_test.cpp)
quadvis_add_test(ao_options_test ao_options_test.cpp)
