# ParaView opens every output: the real pvbatch (Debian's paraview, under xvfb-run) runs
# tools/paraview/show.py on an ao, a los and a visibility result, and the test checks what it
# read and the screenshot it saved. Registered only when configure found ParaView (see the top
# CMakeLists.txt; -DQUADVIS_REQUIRE_PARAVIEW=ON makes its absence an error).
if(QUADVIS_HAVE_PARAVIEW)
  # As quadvis_add_test, plus a resource lock: two `xvfb-run -a` started at the same moment can
  # pick the same display number, so these tests never run at the same time under ctest -j.
  add_executable(paraview_test paraview_test.cpp)
  target_link_libraries(paraview_test PRIVATE quadvis_test_support quadvis_warnings quadvis_opt)
  add_dependencies(paraview_test quadvis)
  target_compile_definitions(paraview_test PRIVATE
    QUADVIS_PVBATCH="${QUADVIS_PVBATCH}"
    QUADVIS_XVFB_RUN="${QUADVIS_XVFB_RUN}"
    QUADVIS_PARAVIEW_PYTHONPATH="${QUADVIS_PARAVIEW_PYTHONPATH}"
    QUADVIS_SHOW_PY="${CMAKE_SOURCE_DIR}/tools/paraview/show.py")
  gtest_discover_tests(paraview_test PROPERTIES LABELS slow RESOURCE_LOCK quadvis_xvfb DISCOVERY_TIMEOUT 60)
endif()
