# VTK XML PolyData writer/reader and atomic output files (lib/src/io/vtk_writer.cpp, atomic_file.cpp).
quadvis_add_test(vtk_writer_test vtk_writer_test.cpp)
