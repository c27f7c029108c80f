# Writing meshes for DCC tools (lib/src/io/openmesh_export.cpp): .ply .obj .off with a value as
# grey vertex colour (and a float property in PLY), every polygon kept.
quadvis_add_test(mesh_export_test mesh_export_test.cpp)
