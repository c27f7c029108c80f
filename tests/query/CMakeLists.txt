quadvis_add_test(ao_test ao_test.cpp)
