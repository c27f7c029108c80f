// Meshes for DCC tools (.ply .obj .off), losing no face: PLY and OFF through OpenMesh's
// writers, OBJ written here.
//
// OpenMesh's writers see a mesh only through the BaseExporter interface. Its stock ExporterT
// reads the faces from a halfedge mesh, and a halfedge mesh cannot hold every face a Mesh may
// have: add_face refuses faces on a non-manifold edge or vertex, duplicates and faces naming a
// vertex twice (NOTES.md), and those would silently vanish from the output. Duplicating
// vertices to attach them would keep the faces but change the vertex numbering, so a bake
// would no longer line up with the mesh it was baked on. So the exporter here keeps the
// vertices (positions, the float property) in a PolyMesh that has no faces at all, and
// answers the writers' face questions from the Mesh's own polygon arrays: every polygon is
// written as the file had it, with its original vertex indices.
//
// What OpenMesh 9.0's writers do, as they behave:
// - PLY writes every *persistent* vertex property of exporter.kernel() whose type it knows
//   (float among them) after the colours, named by the property's name; no option asks for it
//   (Options::Custom is a reader option). Binary PLY stores a face's vertex count as uchar,
//   so a polygon of more than 255 vertices would be written wrong: then the PLY is ASCII,
//   where the count is printed as a number.
// - OFF writes "COFF" and the colour as three integers 0..255 after the position.
// - OBJ refuses Options::VertexColor ("VertexColor not supported by OBJ Writer"), and an OBJ
//   without the colour would carry no bake at all. So OBJ is written here, with the colour as
//   three floats after the position ("v x y z r g b"), the de-facto extension MeshLab and
//   Blender read, and which OpenMesh's own OBJ reader reads back.
// - In ASCII, numbers are printed with the stream's precision, which the writer sets from its
//   precision argument: 9 significant digits, so every float reads back as itself.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/Options.hh>
#include <OpenMesh/Core/IO/exporter/ExporterT.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iostream>
#include <locale>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace quadvis::io {

namespace {

namespace fs = std::filesystem;

/// Holds the vertices only; faces are never added to it (see the top of the file).
using VertexMesh = OpenMesh::PolyMesh_ArrayKernelT<>;

/// The vertices from `VertexMesh`, their colours from `grey` (one level per vertex, or none),
/// the faces from the Mesh's polygons. The colours are answered here rather than stored as
/// VertexMesh's colour property: g++ 12 warns (-Wmaybe-uninitialized) inside OpenMesh's
/// headers when that property grows, as its colour type leaves its bytes uninitialised.
class PolygonExporter final : public OpenMesh::IO::ExporterT<VertexMesh> {
public:
  PolygonExporter(const VertexMesh& vertices, const Mesh& mesh, std::vector<unsigned char> grey)
      : OpenMesh::IO::ExporterT<VertexMesh>(vertices), mesh_(mesh), grey_(std::move(grey)) {}

  bool has_vertex_colors() const override { return !grey_.empty(); }
  OpenMesh::Vec3uc color(OpenMesh::VertexHandle v) const override {
    const unsigned char g = level(v);
    return {g, g, g};
  }
  OpenMesh::Vec4uc colorA(OpenMesh::VertexHandle v) const override {
    const unsigned char g = level(v);
    return {g, g, g, 255};
  }
  OpenMesh::Vec3ui colori(OpenMesh::VertexHandle v) const override {
    const unsigned g = level(v);
    return {g, g, g};
  }
  OpenMesh::Vec4ui colorAi(OpenMesh::VertexHandle v) const override {
    const unsigned g = level(v);
    return {g, g, g, 255u};
  }
  OpenMesh::Vec3f colorf(OpenMesh::VertexHandle v) const override {
    const float g = float(level(v)) / 255.0f;
    return {g, g, g};
  }
  OpenMesh::Vec4f colorAf(OpenMesh::VertexHandle v) const override {
    const float g = float(level(v)) / 255.0f;
    return {g, g, g, 1.0f};
  }

  unsigned int get_vhandles(OpenMesh::FaceHandle face, std::vector<OpenMesh::VertexHandle>& out) const override {
    const auto k = static_cast<std::size_t>(face.idx());
    out.clear();
    for (std::uint32_t i = mesh_.polygon_offsets[k]; i < mesh_.polygon_offsets[k + 1]; ++i)
      out.emplace_back(static_cast<int>(mesh_.polygon_indices[i]));
    return static_cast<unsigned int>(out.size());
  }
  std::size_t n_faces() const override { return mesh_.polygon_count(); }
  bool is_triangle_mesh() const override { return false; }

private:
  unsigned char level(OpenMesh::VertexHandle v) const {
    return grey_.empty() ? 0 : grey_[static_cast<std::size_t>(v.idx())];
  }
  const Mesh& mesh_;
  std::vector<unsigned char> grey_;
};

/// OpenMesh's writers are singletons keeping per-call state, and its log streams are global:
/// one write through OpenMesh at a time.
std::mutex& writer_mutex() {
  static std::mutex mutex;
  return mutex;
}

/// While alive, OpenMesh's log streams go into a string: a writer that complains must not
/// print half a message of its own beside ours; its last line becomes the detail of ours.
class OpenMeshLogCapture {
public:
  OpenMeshLogCapture()
      : err_(omerr().disconnect(std::cerr)), log_(omlog().disconnect(std::clog)), out_(omout().disconnect(std::cout)) {
    for (auto* stream : {&omerr(), &omlog(), &omout()}) stream->connect(text_);
  }
  ~OpenMeshLogCapture() {
    for (auto* stream : {&omerr(), &omlog(), &omout()}) stream->disconnect(text_);
    if (err_) omerr().connect(std::cerr);
    if (log_) omlog().connect(std::clog);
    if (out_) omout().connect(std::cout);
  }
  OpenMeshLogCapture(const OpenMeshLogCapture&) = delete;
  OpenMeshLogCapture& operator=(const OpenMeshLogCapture&) = delete;

  std::string last_line() const {
    std::istringstream in(text_.str());
    std::string line, last;
    while (std::getline(in, line))
      if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
    return last;
  }

private:
  bool err_, log_, out_;
  std::ostringstream text_;
};

std::string lower_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

/// A PLY property name is one header token; these would also collide with what the writer emits.
void check_value_name(const std::string& name) {
  if (name.empty() || name.find_first_of(" \t\r\n") != std::string::npos)
    throw std::invalid_argument("write_mesh: value name \"" + name + "\" is not a PLY property name");
  for (const char* taken : {"x", "y", "z", "red", "green", "blue", "alpha", "nx", "ny", "nz", "u", "v", "s", "t"})
    if (name == taken) throw std::invalid_argument("write_mesh: value name \"" + name + "\" is a standard PLY property");
}

/// [0, 1] with NaN as 0: what a colour channel can hold.
float clamp_unit(float value) { return value > 0.0f ? (value < 1.0f ? value : 1.0f) : 0.0f; }

/// [0, 1] to 0..255, rounded; NaN and values outside clamp to the nearest end (NaN to black).
unsigned char grey_level(float value) { return static_cast<unsigned char>(std::lround(clamp_unit(value) * 255.0f)); }

/// Appends ' ' and the shortest text that reads back as the same float (C locale by definition).
void append_float(std::string& out, float x) {
  char buffer[32];
  const auto end = std::to_chars(buffer, buffer + sizeof buffer, x).ptr;
  out += ' ';
  out.append(buffer, end);
}

/// OBJ with the value as a float grey vertex colour (see the top of the file for why not OpenMesh).
void write_obj(const fs::path& path, const fs::path& tmp, const Mesh& mesh, std::span<const float> value) {
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw RunError(path.string() + ": cannot create the output file");
  std::string text = "# quadvis: " + std::to_string(mesh.vertex_count()) + " vertices, " +
                     std::to_string(mesh.polygon_count()) + " faces" +
                     (value.empty() ? "" : "; vertex colour (r g b after x y z) = the baked value") + "\n";
  // Written a few thousand lines at a time: one string for a scan of millions of vertices would
  // double the memory the bake needs.
  const auto flush_if_large = [&] {
    if (text.size() < (1u << 20)) return;
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    text.clear();
  };
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const Vec3f& p = mesh.positions[v];
    text += 'v';
    for (const float x : {p.x, p.y, p.z}) append_float(text, x);
    if (!value.empty()) {
      // The exact value, not an 8-bit level: OBJ colours are floats.
      const float g = clamp_unit(value[v]);
      for (int c = 0; c < 3; ++c) append_float(text, g);
    }
    text += '\n';
    flush_if_large();
  }
  for (std::size_t k = 0; k < mesh.polygon_count(); ++k) {
    text += 'f';
    for (std::uint32_t i = mesh.polygon_offsets[k]; i < mesh.polygon_offsets[k + 1]; ++i) {
      text += ' ';
      text += std::to_string(std::uint64_t(mesh.polygon_indices[i]) + 1);  // OBJ counts from 1
    }
    text += '\n';
    flush_if_large();
  }
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw RunError(path.string() + ": cannot write the mesh");
}

}  // namespace

void write_mesh(const fs::path& path, const Mesh& mesh, std::span<const float> value, const std::string& value_name) {
  const std::string ext = lower_extension(path);
  if (ext != ".ply" && ext != ".obj" && ext != ".off")
    throw InputError(path.string() + ": unknown mesh output extension '" + path.extension().string() +
                     "' (expected .ply .obj .off)");
  if (!value.empty() && value.size() != mesh.vertex_count())
    throw std::invalid_argument("write_mesh: " + std::to_string(value.size()) + " values for " +
                                std::to_string(mesh.vertex_count()) + " vertices");
  const bool with_value = !value.empty();
  if (with_value && ext == ".ply") check_value_name(value_name);
  if (ext == ".obj") {
    write_atomically(path, [&](const fs::path& tmp) { write_obj(path, tmp, mesh, value); });
    return;
  }

  VertexMesh vertices;
  vertices.reserve(mesh.vertex_count(), 0, 0);
  for (const Vec3f& p : mesh.positions) vertices.add_vertex(VertexMesh::Point(p.x, p.y, p.z));
  OpenMesh::IO::Options options = OpenMesh::IO::Options::Default;
  OpenMesh::VPropHandleT<float> property;
  std::vector<unsigned char> grey;
  if (with_value) {
    options += OpenMesh::IO::Options::VertexColor;
    grey.resize(value.size());
    std::transform(value.begin(), value.end(), grey.begin(), grey_level);
    if (ext == ".ply") {
      vertices.add_property(property, value_name);
      vertices.property(property).set_persistent(true);  // what makes the PLY writer write it
      std::copy(value.begin(), value.end(), vertices.property(property).data_vector().begin());
    }
  }
  if (ext == ".ply") {
    bool small_polygons = true;
    for (std::size_t k = 0; k < mesh.polygon_count() && small_polygons; ++k)
      small_polygons = mesh.polygon_offsets[k + 1] - mesh.polygon_offsets[k] <= 255;
    // Binary keeps every float exactly and is a fraction of the size; see the top of the file.
    if (small_polygons) options += OpenMesh::IO::Options::Binary;
  }
  PolygonExporter exporter(vertices, mesh, std::move(grey));

  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw RunError(path.string() + ": cannot create the output file");
    out.imbue(std::locale::classic());  // "1.5", never "1,5", whatever the global locale says
    bool ok = false;
    std::string complaint;
    {
      const std::lock_guard lock(writer_mutex());
      const OpenMeshLogCapture capture;
      ok = OpenMesh::IO::IOManager().write(out, ext.substr(1), exporter, options, 9);
      complaint = capture.last_line();
    }
    out.close();  // flushes: a full disk shows here, not in the writer's result
    if (!ok || !out)
      throw RunError(path.string() + ": cannot write the mesh" + (complaint.empty() ? "" : " (" + complaint + ")"));
  });
}

}  // namespace quadvis::io
