# The CGAL oracle tracer against analytic scenes, a brute-force double-precision oracle and a real mesh.
quadvis_add_test(cgal_tracer_test cgal_tracer_test.cpp)
# The cross-check (check.hpp): classifier, broken tracers, determinism, ray sets.
quadvis_add_test(check_compare_test check_compare_test.cpp)
# Every tracer against CGAL on the generated scenes, 10^5 rays a scene.
quadvis_add_test(check_scenes_test check_scenes_test.cpp)
# The quad-BVH against CGAL on three libcgal-demo meshes, 150,000 rays each.
quadvis_add_test(check_real_meshes_test check_real_meshes_test.cpp LABELS slow)
