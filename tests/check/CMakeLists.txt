# The CGAL oracle tracer against analytic scenes, a brute-force double-precision oracle and a real mesh.
quadvis_add_test(cgal_tracer_test cgal_tracer_test.cpp)
