# Mesh import (OpenMesh's readers behind quadvis's own importer and pre-checks) and the mesh
# diagnostics. The tests write OM files through OpenMesh's writer, hence OpenMeshCore here.
quadvis_add_test(import_test
  import_test.cpp
  import_topology_test.cpp
  import_errors_test.cpp
  import_robustness_test.cpp
  import_real_mesh_test.cpp
  diagnose_test.cpp)
target_link_libraries(import_test PRIVATE OpenMeshCore)

# The memory estimate and the before-reading check of read_mesh (memory.hpp).
quadvis_add_test(memory_estimate_test memory_estimate_test.cpp)
