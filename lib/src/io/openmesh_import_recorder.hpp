#pragma once
// Private to openmesh_import.cpp: the importers OpenMesh's readers talk to.
//
// OpenMesh's own importer (ImporterT) builds a halfedge mesh as the file is read, and so drops
// every face that mesh cannot hold (non-manifold, repeated vertex). These importers only write
// down what the reader hands over, as it arrives, into flat arrays; every handle the reader
// passes is bounds-checked here, because OpenMesh's readers pass on whatever the file says.

#include <quadvis/vec3.hpp>

#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace quadvis::io::detail {

/// Double to float without undefined behaviour beyond float's range (such values become ±inf,
/// which the importer then reports as non-finite).
inline float narrow(double d) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (std::isnan(d)) return std::numeric_limits<float>::quiet_NaN();
  if (d > kMax) return std::numeric_limits<float>::infinity();
  if (d < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(d);
}

/// Records vertices, per-vertex normals and faces (as vertex index lists) exactly as the reader
/// delivers them. Used for OBJ, OFF, PLY and STL, whose readers only add vertices and faces.
class RecordingImporter : public OpenMesh::IO::BaseImporter {
public:
  using VertexHandle = OpenMesh::VertexHandle;
  using HalfedgeHandle = OpenMesh::HalfedgeHandle;
  using FaceHandle = OpenMesh::FaceHandle;
  using EdgeHandle = OpenMesh::EdgeHandle;

  std::vector<Vec3f> positions;
  std::vector<Vec3f> normals;              ///< sized like positions once any normal arrives
  std::vector<std::uint8_t> has_normal;    ///< per vertex: a normal arrived
  std::vector<std::uint32_t> face_offsets{0};
  std::vector<std::int32_t> face_indices;  ///< as the reader passed them: may be out of range
  std::size_t declared_vertices = 0, declared_faces = 0;
  bool reserve_called = false;
  std::string problem;  ///< first inconsistency in the calls (empty: none)

  std::size_t face_count() const { return face_offsets.size() - 1; }

  // --- what the readers call -----------------------------------------------------------------
  VertexHandle add_vertex(const OpenMesh::Vec3f& p) override { return push_vertex({p[0], p[1], p[2]}); }
  VertexHandle add_vertex(const OpenMesh::Vec3d& p) override {
    return push_vertex({narrow(p[0]), narrow(p[1]), narrow(p[2])});
  }
  VertexHandle add_vertex() override { return push_vertex({}); }  // PLY: position follows by set_point
  void set_point(VertexHandle v, const OpenMesh::Vec3f& p) override {
    if (check_vertex(v, "a position")) positions[static_cast<std::size_t>(v.idx())] = {p[0], p[1], p[2]};
  }
  void set_normal(VertexHandle v, const OpenMesh::Vec3f& n) override { store_normal(v, {n[0], n[1], n[2]}); }
  void set_normal(VertexHandle v, const OpenMesh::Vec3d& n) override {
    store_normal(v, {narrow(n[0]), narrow(n[1]), narrow(n[2])});
  }
  FaceHandle add_face(const VHandles& vertices) override {
    for (const VertexHandle v : vertices) face_indices.push_back(v.idx());
    face_offsets.push_back(static_cast<std::uint32_t>(face_indices.size()));
    on_face_added();
    return FaceHandle(static_cast<int>(face_count() - 1));
  }
  void reserve(unsigned int nv, unsigned int /*ne*/, unsigned int nf) override {
    reserve_called = true;
    declared_vertices = nv;
    declared_faces = nf;
    // The counts were checked against the file size before the reader ran, so they are safe.
    positions.reserve(nv);
    face_offsets.reserve(std::size_t{nf} + 1);
    face_indices.reserve(3 * std::size_t{nf});
  }
  std::size_t n_vertices() const override { return positions.size(); }
  std::size_t n_faces() const override { return face_count(); }
  std::size_t n_edges() const override { return 0; }

  // Halfedge topology comes only from OM files (OmImporter); from any other reader it is a surprise.
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return unexpected<HalfedgeHandle>(); }
  FaceHandle add_face(HalfedgeHandle) override { return unexpected<FaceHandle>(); }
  void set_halfedge(VertexHandle, HalfedgeHandle) override { unexpected<int>(); }
  void set_next(HalfedgeHandle, HalfedgeHandle) override { unexpected<int>(); }
  void set_face(HalfedgeHandle, FaceHandle) override { unexpected<int>(); }

  // Attributes quadvis does not keep: colours, texture coordinates, status, face normals.
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4f&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_status(EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void request_face_texcoords2D() override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4f&) override {}
  void add_texture_information(int, std::string) override {}

protected:
  virtual void on_vertex_added() {}
  virtual void on_face_added() {}

  void note(const std::string& what) {
    if (problem.empty()) problem = what;
  }
  bool check_vertex(VertexHandle v, const char* what) {
    if (v.idx() >= 0 && static_cast<std::size_t>(v.idx()) < positions.size()) return true;
    note(std::string("the reader set ") + what + " for vertex " + std::to_string(v.idx()) + ", which does not exist");
    return false;
  }

private:
  VertexHandle push_vertex(Vec3f p) {
    positions.push_back(p);
    if (!normals.empty()) {
      normals.emplace_back();
      has_normal.push_back(0);
    }
    on_vertex_added();
    return VertexHandle(static_cast<int>(positions.size() - 1));
  }
  void store_normal(VertexHandle v, Vec3f n) {
    if (!check_vertex(v, "a normal")) return;
    if (normals.empty()) {
      normals.resize(positions.size());
      has_normal.resize(positions.size(), 0);
    }
    normals[static_cast<std::size_t>(v.idx())] = n;
    has_normal[static_cast<std::size_t>(v.idx())] = 1;
  }
  template <class Handle>
  Handle unexpected() {
    note("the reader passed halfedge topology, which only OM files have");
    return Handle{};
  }
};

/// For OM files: OpenMesh's OM reader needs a real OpenMesh kernel (for custom properties) and,
/// from OM version 2 on, sends halfedge topology instead of vertex lists. This importer keeps
/// such a kernel, feeds it only handles that are in range (a corrupt file cannot make it write
/// out of bounds), and afterwards walks each face's halfedge loop into a vertex list.
class OmImporter : public RecordingImporter {
public:
  using RecordingImporter::add_face;

  OpenMesh::BaseKernel* kernel() override { return &kernel_; }

  HalfedgeHandle add_edge(VertexHandle from, VertexHandle to) override {
    // Created even when a vertex is out of range (the import fails on `problem` afterwards):
    // the reader restores edge properties by the header's count, which must match the kernel's.
    check_vertex(from, "an edge");
    check_vertex(to, "an edge");
    return kernel_.new_edge(from, to);
  }
  FaceHandle add_face(HalfedgeHandle h) override {
    face_halfedges_.push_back(h.idx());
    return kernel_.new_face();
  }
  void set_halfedge(VertexHandle v, HalfedgeHandle) override { check_vertex(v, "a halfedge"); }
  void set_next(HalfedgeHandle h, HalfedgeHandle next) override {
    if (check_halfedge(h) && check_halfedge(next)) kernel_.set_next_halfedge_handle(h, next);
  }
  void set_face(HalfedgeHandle h, FaceHandle f) override {
    if (check_halfedge(h)) kernel_.set_face_handle(h, f);  // faces may come later: checked in the walk
  }

  /// Turns the halfedge faces (if any) into vertex lists, appended to face_offsets/indices.
  /// Returns false (with `problem` set) when a loop leaves the mesh or does not close.
  bool faces_from_halfedges() {
    const std::size_t nh = kernel_.n_halfedges();
    for (std::size_t f = 0; f < face_halfedges_.size(); ++f) {
      const int start = face_halfedges_[f];
      if (start < 0 || static_cast<std::size_t>(start) >= nh) {
        note("face " + std::to_string(f) + " starts at halfedge " + std::to_string(start) + ", which does not exist");
        return false;
      }
      HalfedgeHandle h(start);
      std::size_t steps = 0;
      do {
        if (kernel_.face_handle(h).idx() != static_cast<int>(f) || ++steps > nh) {
          note("the halfedge loop of face " + std::to_string(f) + " is broken");
          return false;
        }
        face_indices.push_back(kernel_.to_vertex_handle(h).idx());
        h = kernel_.next_halfedge_handle(h);
        if (h.idx() < 0 || static_cast<std::size_t>(h.idx()) >= nh) {
          note("the halfedge loop of face " + std::to_string(f) + " leaves the mesh");
          return false;
        }
      } while (h.idx() != start);
      face_offsets.push_back(static_cast<std::uint32_t>(face_indices.size()));
    }
    return true;
  }
  bool has_halfedge_faces() const { return !face_halfedges_.empty(); }

protected:
  void on_vertex_added() override { kernel_.new_vertex(); }
  void on_face_added() override { kernel_.new_face(); }  // vertex-list faces (OM before version 2)

private:
  bool check_halfedge(HalfedgeHandle h) {
    if (h.idx() >= 0 && static_cast<std::size_t>(h.idx()) < kernel_.n_halfedges()) return true;
    note("the file refers to halfedge " + std::to_string(h.idx()) + ", which does not exist");
    return false;
  }
  OpenMesh::PolyMesh_ArrayKernelT<> kernel_;
  std::vector<int> face_halfedges_;
};

}  // namespace quadvis::io::detail
