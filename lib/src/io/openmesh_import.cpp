// Mesh import through OpenMesh's readers, losing nothing, refusing what they would misread.
//
// The steps of read_mesh():
//   1. pre-check the file with a walk that follows the OpenMesh reader's own grammar
//      (openmesh_import_scan.hpp, _ply.hpp, _om.hpp): every number, count and index, the
//      file's length against its header. OpenMesh's readers check almost nothing (see there),
//      so this is what makes a bad file an error instead of a crash, a hang or a wrong mesh;
//   2. read it with OpenMesh::IO::IOManager into an importer that records what arrives
//      (openmesh_import_recorder.hpp), OpenMesh's log output captured, not printed;
//   3. cross-check what arrived against the pre-check (counts, and for OBJ/STL the faces), and
//      keep the faces as the file writes them where the reader alters them (OBJ, STL);
//   4. when asked (MeshDiagnosis::full): count the faces OpenMesh's halfedge mesh would refuse,
//      then diagnose().
//
// Decision on faces with fewer than 3 vertices: they are an input error, never skipped.
// MeshDiagnostics has no counter for skipped faces, and a skipped face would be lost without
// a trace, which SPEC.md forbids; a repeated-index face of 3 or more indices is kept.
//
// Vertex and face numbers in messages count from 0 in file order (as OFF and PLY indices do),
// except for OBJ, where vertices are numbered from 1 as the file's faces refer to them.
#include <quadvis/io.hpp>
#include <quadvis/memory.hpp>

#include "io/openmesh_import_file.hpp"
#include "io/openmesh_import_om.hpp"
#include "io/openmesh_import_ply.hpp"
#include "io/openmesh_import_recorder.hpp"
#include "io/openmesh_import_scan.hpp"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/Options.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <exception>
#include <iostream>
#include <mutex>
#include <optional>
#include <streambuf>
#include <string>
#include <type_traits>

namespace quadvis::io {

namespace {

using namespace detail;

enum class Format { obj, off, ply, stl, om };

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
  return ext;
}

std::optional<Format> format_of(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".obj") return Format::obj;
  if (ext == ".off") return Format::off;
  if (ext == ".ply") return Format::ply;
  if (ext == ".stl") return Format::stl;
  if (ext == ".om") return Format::om;
  return std::nullopt;
}

/// OpenMesh's readers are singletons with per-file state, and its log streams are global:
/// one import (or halfedge check) through OpenMesh at a time.
std::mutex& openmesh_mutex() {
  static std::mutex m;
  return m;
}

/// A stream buffer that keeps only the last non-blank line written to it (bounded memory: the
/// halfedge check alone makes OpenMesh print a line per refused face).
class LastLineBuffer : public std::streambuf {
public:
  std::string last_line() const { return is_blank(current_) ? last_ : current_; }

protected:
  int_type overflow(int_type c) override {
    if (c == traits_type::eof()) return traits_type::not_eof(c);
    if (c == '\n') {
      if (!is_blank(current_)) last_ = current_;
      current_.clear();
    } else if (current_.size() < 500) {
      current_ += traits_type::to_char_type(c);
    }
    return c;
  }

private:
  static bool is_blank(const std::string& s) { return s.find_first_not_of(" \t\r") == std::string::npos; }
  std::string current_, last_;
};

/// While alive, OpenMesh's omerr/omlog/omout write into a LastLineBuffer instead of the
/// terminal: a reader complaining about a file we then report (or accept) must not print
/// messages of its own. The streams' buffers are swapped rather than their targets
/// re-connected, because OpenMesh's mostream::disconnect leaks the target it removes.
class CapturedOpenMeshOutput {
public:
  CapturedOpenMeshOutput() : err_(omerr().rdbuf(&text_)), log_(omlog().rdbuf(&text_)), out_(omout().rdbuf(&text_)) {}
  CapturedOpenMeshOutput(const CapturedOpenMeshOutput&) = delete;
  CapturedOpenMeshOutput& operator=(const CapturedOpenMeshOutput&) = delete;
  ~CapturedOpenMeshOutput() {
    omerr().rdbuf(err_);
    omlog().rdbuf(log_);
    omout().rdbuf(out_);
  }
  /// The last non-empty line OpenMesh wrote, for an error message.
  std::string last_line() const { return text_.last_line(); }

private:
  LastLineBuffer text_;
  std::streambuf* err_;
  std::streambuf* log_;
  std::streambuf* out_;
};

FileScan pre_check(Format format, const std::filesystem::path& file, const MappedFile& bytes) {
  switch (format) {
    case Format::obj: return scan_obj(file, bytes);
    case Format::off: return scan_off(file, bytes);
    case Format::ply: return scan_ply(file, bytes);
    case Format::stl: return scan_stl(file, bytes);
    case Format::om: break;
  }
  FileScan scan = scan_om(file, bytes);
  walk_om(file, bytes, {scan.vertices, scan.faces, load<std::uint32_t>(bytes.data() + 12, false)});
  return scan;
}

/// Runs OpenMesh's reader for the file's extension with `importer`; true when it reports success.
bool read_with_openmesh(const std::filesystem::path& file, OpenMesh::IO::BaseImporter& importer,
                        OpenMesh::IO::Options& options, std::string& complaint) {
  const std::lock_guard lock(openmesh_mutex());
  const CapturedOpenMeshOutput capture;
  bool ok = false;
  try {
    ok = OpenMesh::IO::IOManager().read(file.string(), importer, options);
  } catch (const std::exception& e) {
    // The OM reader throws for a custom property of a type it does not know ("Type not
    // supported: x", a fuzzing find: regressions/mesh_om/custom_property_of_unknown_type.om);
    // whatever it throws is a file it cannot read, said with the file's name.
    complaint = e.what();
    return false;
  }
  complaint = capture.last_line();
  return ok;
}

[[noreturn]] void fail_reader(const std::filesystem::path& file, const std::string& what) {
  fail(file, "malformed: " + what);
}

/// The reader removes repeated indices from an OBJ face (keeping first occurrences) and drops
/// it when fewer than 3 remain; this applies the same rule to a face as the file writes it.
void obj_reader_view(const std::uint32_t* begin, const std::uint32_t* end, std::vector<std::int32_t>& out) {
  out.clear();
  for (const std::uint32_t* p = begin; p != end; ++p)
    if (std::find(out.begin(), out.end(), static_cast<std::int32_t>(*p)) == out.end()) out.push_back(static_cast<std::int32_t>(*p));
}

/// OBJ: the faces kept are the pre-check's; they must be what the reader delivered, before its
/// removal of repeated indices.
void cross_check_obj(const std::filesystem::path& file, const FileScan& scan, const RecordingImporter& rec) {
  std::vector<std::int32_t> expected;
  std::size_t r = 0;
  for (std::size_t k = 0; k < scan.faces; ++k) {
    obj_reader_view(scan.face_indices.data() + scan.face_offsets[k], scan.face_indices.data() + scan.face_offsets[k + 1],
                    expected);
    if (expected.size() < 3) continue;
    const bool same = r < rec.face_count() &&
                      std::equal(expected.begin(), expected.end(), rec.face_indices.begin() + rec.face_offsets[r],
                                 rec.face_indices.begin() + rec.face_offsets[r + 1]);
    if (!same) fail_reader(file, "OpenMesh's OBJ reader and quadvis's check disagree on face " + std::to_string(k + 1));
    ++r;
  }
  if (r != rec.face_count()) fail_reader(file, "OpenMesh's OBJ reader delivered more faces than the file has");
}

/// STL: the triangles and merged positions kept are the pre-check's. The reader merges with a
/// tolerance of FLT_MIN and drops triangles with two corners merged; compare by position.
void cross_check_stl(const std::filesystem::path& file, const FileScan& scan, const RecordingImporter& rec) {
  auto near = [](Vec3f a, Vec3f b) {
    return std::fabs(a.x - b.x) <= FLT_MIN && std::fabs(a.y - b.y) <= FLT_MIN && std::fabs(a.z - b.z) <= FLT_MIN;
  };
  std::size_t r = 0;
  for (std::size_t t = 0; t < scan.faces; ++t) {
    const std::uint32_t* c = scan.face_indices.data() + 3 * t;
    const Vec3f p[3] = {scan.positions[c[0]], scan.positions[c[1]], scan.positions[c[2]]};
    if (near(p[0], p[1]) || near(p[1], p[2]) || near(p[0], p[2])) continue;
    bool same = r < rec.face_count() && rec.face_offsets[r + 1] - rec.face_offsets[r] == 3;
    for (int k = 0; same && k < 3; ++k) {
      const std::int32_t v = rec.face_indices[rec.face_offsets[r] + k];
      same = v >= 0 && static_cast<std::size_t>(v) < rec.positions.size() && near(rec.positions[v], p[k]);
    }
    if (!same) fail_reader(file, "OpenMesh's STL reader and quadvis's check disagree on triangle " + std::to_string(t));
    ++r;
  }
  if (r != rec.face_count()) fail_reader(file, "OpenMesh's STL reader delivered more triangles than the file has");
}

/// OFF, PLY, OM: what arrived must be what the header declares, as the pre-check read it and
/// as the reader announced it through reserve() (OFF and PLY).
void cross_check_counts(const std::filesystem::path& file, const FileScan& scan, const RecordingImporter& rec) {
  const std::size_t vertices = rec.positions.size(), faces = rec.face_count();
  if (rec.reserve_called && rec.declared_vertices != vertices) fail_truncated(file, rec.declared_vertices, vertices, "vertex");
  if (rec.reserve_called && rec.declared_faces != faces) fail_truncated(file, rec.declared_faces, faces, "face");
  if (vertices != scan.vertices) fail_truncated(file, scan.vertices, vertices, "vertex");
  if (faces != scan.faces) fail_truncated(file, scan.faces, faces, "face");
}

/// Normals from the file, when it has one for every vertex a face uses (OBJ gives normals per
/// face corner, so a file may cover only some). Otherwise none: callers compute their own
/// rather than trust a partial set. Vertices no face uses get a zero normal.
std::vector<Vec3f> file_normals(const std::filesystem::path& file, RecordingImporter& rec,
                                const std::vector<std::uint32_t>& face_indices, bool vertex_numbers_from_one) {
  if (rec.normals.empty()) return {};
  for (const std::uint32_t v : face_indices)
    if (!rec.has_normal[v]) return {};
  for (std::size_t v = 0; v < rec.normals.size(); ++v)
    if (rec.has_normal[v] && !is_finite(rec.normals[v]))
      fail(file, "vertex " + std::to_string(v + (vertex_numbers_from_one ? 1 : 0)) + " has a non-finite normal");
  return std::move(rec.normals);
}

template <class Index>
bool in_range(Index i, std::size_t n) {
  if constexpr (std::is_signed_v<Index>)
    if (i < 0) return false;
  return static_cast<std::uint64_t>(i) < n;
}

/// Bounds of the final arrays, whatever path they came by: the Mesh invariants.
template <class Index>
void check_invariants(const std::filesystem::path& file, const std::vector<Vec3f>& positions,
                      const std::vector<std::uint32_t>& offsets, const std::vector<Index>& indices) {
  for (std::size_t v = 0; v < positions.size(); ++v)
    if (!is_finite(positions[v])) fail(file, "vertex " + std::to_string(v) + " has a non-finite coordinate");
  for (std::size_t f = 0; f + 1 < offsets.size(); ++f) {
    const std::size_t n = offsets[f + 1] - offsets[f];
    if (n < 3) fail(file, "face " + std::to_string(f) + " has " + plural(n, "vertex") + " (a face needs at least 3)");
    for (std::size_t i = offsets[f]; i < offsets[f + 1]; ++i)
      if (!in_range(indices[i], positions.size()))
        fail(file, "face " + std::to_string(f) + " refers to vertex " + std::to_string(indices[i]) + ", mesh has " +
                       plural(positions.size(), "vertex"));
  }
}

/// Faces OpenMesh's halfedge mesh cannot hold: those naming a vertex twice (its add_face would
/// be corrupted by them, so they are counted without trying) and those add_face refuses
/// (complex edges or vertices: non-manifold, or a duplicate of a face already in).
std::size_t count_halfedge_rejected_faces(const Mesh& mesh) {
  OpenMesh::PolyMesh_ArrayKernelT<> halfedge_mesh;
  // Euler: a surface has about as many edges as vertices and faces together.
  halfedge_mesh.reserve(mesh.vertex_count(), mesh.vertex_count() + mesh.polygon_count(), mesh.polygon_count());
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) halfedge_mesh.new_vertex();
  std::vector<OpenMesh::VertexHandle> handles;
  std::vector<std::uint32_t> sorted;
  std::size_t rejected = 0;
  const std::lock_guard lock(openmesh_mutex());
  const CapturedOpenMeshOutput quiet;  // add_face reports each refusal on omerr
  for (std::size_t k = 0; k < mesh.polygon_count(); ++k) {
    const auto begin = mesh.polygon_indices.begin() + mesh.polygon_offsets[k];
    const auto end = mesh.polygon_indices.begin() + mesh.polygon_offsets[k + 1];
    sorted.assign(begin, end);
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) {
      ++rejected;
      continue;
    }
    handles.clear();
    for (auto it = begin; it != end; ++it) handles.emplace_back(static_cast<int>(*it));
    if (!halfedge_mesh.add_face(handles).is_valid()) ++rejected;
  }
  return rejected;
}

}  // namespace

bool is_mesh_extension(const std::filesystem::path& path) { return format_of(path).has_value(); }

Mesh read_mesh(const std::filesystem::path& path, MeshDiagnosis diagnosis) {
  return read_mesh(path, BeforeReading{}, diagnosis);
}

Mesh read_mesh(const std::filesystem::path& path, const BeforeReading& before_reading, MeshDiagnosis diagnosis) {
  const std::optional<Format> format = format_of(path);
  if (!format) {
    const std::string ext = path.extension().string();
    fail(path, (ext.empty() ? std::string("no file extension") : "unknown mesh extension " + quote_token(ext)) +
                   " (expected .obj .off .ply .stl .om)");
  }
  const MappedFile bytes(path);
  if (bytes.size() == 0) fail(path, "empty file");

  // 1. The pre-check: every problem OpenMesh's reader would not notice is reported here.
  FileScan scan = pre_check(*format, path, bytes);
  if (scan.faces == 0) fail(path, "empty mesh (no faces)");
  if (before_reading) {
    // The index limits first, from the same counts: a mesh too large for them is told so, not that
    // it needs too much memory (OM's corners are an upper bound: checked after reading, below).
    if (*format != Format::om)
      check_mesh_size(path, scan.vertices, scan.corners > 2 * scan.faces ? scan.corners - 2 * scan.faces : 0,
                      scan.corners);
    static constexpr MeshCounts::Format kFormats[] = {MeshCounts::Format::obj, MeshCounts::Format::off,
                                                      MeshCounts::Format::ply, MeshCounts::Format::stl,
                                                      MeshCounts::Format::om};
    before_reading(MeshCounts{kFormats[static_cast<int>(*format)], bytes.size(), scan.vertices, scan.faces,
                              scan.corners, scan.normals});
  }

  // 2. OpenMesh's reader.
  OmImporter om;  // for OM files; the others need no kernel
  RecordingImporter plain;
  RecordingImporter& rec = *format == Format::om ? om : plain;
  OpenMesh::IO::Options options = OpenMesh::IO::Options::VertexNormal;
  std::string complaint;
  if (!read_with_openmesh(path, rec, options, complaint))
    fail_reader(path, "OpenMesh's reader refused the file" + (complaint.empty() ? std::string() : " (" + complaint + ")"));
  if (!rec.problem.empty()) fail_reader(path, rec.problem);
  if (*format == Format::om && !om.faces_from_halfedges()) fail_reader(path, rec.problem);

  // 3. Cross-check, and pick the faces and positions to keep.
  std::vector<Vec3f> positions;
  std::vector<std::uint32_t> offsets, indices;
  switch (*format) {
    case Format::obj:
      if (rec.positions.size() != scan.vertices) fail_truncated(path, scan.vertices, rec.positions.size(), "vertex");
      cross_check_obj(path, scan, rec);
      break;
    case Format::stl:
      cross_check_stl(path, scan, rec);
      break;
    default:
      cross_check_counts(path, scan, rec);
  }
  positions = *format == Format::stl ? std::move(scan.positions) : std::move(rec.positions);
  {
    // From the arrays' sizes, not their 32-bit offsets (which a mesh this large would wrap).
    const std::uint64_t faces = (scan.faces_from_scan ? scan.face_offsets.size() : rec.face_offsets.size()) - 1;
    const std::uint64_t corners = scan.faces_from_scan ? scan.face_indices.size() : rec.face_indices.size();
    check_mesh_size(path, positions.size(), corners > 2 * faces ? corners - 2 * faces : 0, corners);
  }
  if (scan.faces_from_scan) {
    offsets = std::move(scan.face_offsets);
    indices = std::move(scan.face_indices);
    check_invariants(path, positions, offsets, indices);
  } else {
    offsets = std::move(rec.face_offsets);
    check_invariants(path, positions, offsets, rec.face_indices);
    indices.assign(rec.face_indices.begin(), rec.face_indices.end());  // all in range now
    rec.face_indices = {};
  }

  Mesh mesh;
  // STL's "has normals" flag is set by its reader but the normals are never filled in.
  if (*format != Format::stl && options.vertex_has_normal())
    mesh.normals = file_normals(path, rec, indices, *format == Format::obj);
  mesh.positions = std::move(positions);
  std::size_t triangle_count = 0;
  for (std::size_t f = 0; f + 1 < offsets.size(); ++f) triangle_count += offsets[f + 1] - offsets[f] - 2;
  mesh.triangles.reserve(triangle_count);
  mesh.triangle_polygon.reserve(triangle_count);
  mesh.polygon_offsets.reserve(offsets.size());
  mesh.polygon_indices.reserve(indices.size());
  for (std::size_t f = 0; f + 1 < offsets.size(); ++f)
    mesh.add_polygon(indices.data() + offsets[f], offsets[f + 1] - offsets[f]);

  // 4. Diagnostics.
  if (diagnosis == MeshDiagnosis::full) {
    mesh.diagnostics.halfedge_rejected_faces = count_halfedge_rejected_faces(mesh);
    diagnose(mesh);
  }
  return mesh;
}

}  // namespace quadvis::io
