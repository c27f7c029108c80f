// Writes the .om seeds of the mesh_om fuzz target through OpenMesh's own writer (the only way to
// get an OM file; make_corpus.py writes the other seeds). Not part of the build:
//   g++ -std=c++20 tests/fuzz/make_om_seeds.cpp -lOpenMeshCore -o /tmp/make_om_seeds
//   /tmp/make_om_seeds tests/fuzz/corpus/mesh_om
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::string folder = argv[1];
  omlog().disable();
  {  // a tetrahedron with vertex normals
    OpenMesh::TriMesh_ArrayKernelT<> m;
    m.request_vertex_normals();
    std::vector<OpenMesh::VertexHandle> v;
    for (const auto& p : {OpenMesh::Vec3f(0, 0, 0), OpenMesh::Vec3f(1, 0, 0), OpenMesh::Vec3f(0, 1, 0),
                          OpenMesh::Vec3f(0, 0, 1)})
      v.push_back(m.add_vertex(p));
    m.add_face(v[0], v[2], v[1]);
    m.add_face(v[0], v[1], v[3]);
    m.add_face(v[0], v[3], v[2]);
    m.add_face(v[1], v[2], v[3]);
    for (const auto vh : m.vertices()) m.set_normal(vh, {0, 0, 1});
    if (!OpenMesh::IO::write_mesh(m, folder + "/tetra_normals.om", OpenMesh::IO::Options::VertexNormal)) return 1;
  }
  {  // a pyramid: one quad and triangles, an open mesh
    OpenMesh::PolyMesh_ArrayKernelT<> m;
    std::vector<OpenMesh::VertexHandle> v;
    for (const auto& p : {OpenMesh::Vec3f(0, 0, 0), OpenMesh::Vec3f(1, 0, 0), OpenMesh::Vec3f(1, 1, 0),
                          OpenMesh::Vec3f(0, 1, 0), OpenMesh::Vec3f(0.5f, 0.5f, 1)})
      v.push_back(m.add_vertex(p));
    m.add_face(std::vector<OpenMesh::VertexHandle>{v[0], v[1], v[2], v[3]});
    m.add_face(std::vector<OpenMesh::VertexHandle>{v[1], v[0], v[4]});
    m.add_face(std::vector<OpenMesh::VertexHandle>{v[2], v[1], v[4]});
    if (!OpenMesh::IO::write_mesh(m, folder + "/pyramid.om")) return 1;
  }
  return 0;
}
