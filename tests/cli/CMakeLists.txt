# End-to-end tests that run the quadvis binary: one test executable per <name>_test.cpp.
file(GLOB _cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src IN LISTS _cli_tests)
  get_filename_component(name ${src} NAME_WE)
  quadvis_add_test(cli_${name} ${src})
  add_dependencies(cli_${name} quadvis)
endforeach()
