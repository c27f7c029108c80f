#pragma once
/// \file Reading meshes and writing results. Implemented in lib/src/io, the only place
/// OpenMesh and VTK types appear; this header shows none of them.

#include <quadvis/mesh.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <variant>
#include <vector>

namespace quadvis::io {

/// Mesh file formats we read, by extension (case-insensitive): .obj .off .ply .stl .om
bool is_mesh_extension(const std::filesystem::path& path);

/// Reads every vertex and every face the file holds (no face dropped, see SPEC.md), then
/// fills mesh.diagnostics (unless `diagnosis` is none). Throws InputError "<file>: <problem>"
/// for a missing/unreadable file, unknown extension, truncated or malformed file, non-finite
/// coordinates, face index out of range, or an empty mesh (no faces).
Mesh read_mesh(const std::filesystem::path& path, MeshDiagnosis diagnosis = MeshDiagnosis::full);

/// Cells of one kind in VTK's offsets/connectivity form: cell k is
/// indices[offsets[k] .. offsets[k+1]).
struct CellArray {
  std::vector<std::uint32_t> offsets{0};
  std::vector<std::uint32_t> indices;
  std::size_t size() const { return offsets.size() - 1; }
  void add(std::initializer_list<std::uint32_t> cell);
};

/// A named array with 1 or 3 components, stored flat (tuple-major).
struct DataArray {
  std::string name;
  int components = 1;
  std::variant<std::vector<float>, std::vector<std::int32_t>, std::vector<std::uint8_t>> values;
  std::size_t tuples() const;
};

/// Metadata written as VTK field data (tool version, options used).
struct FieldEntry {
  std::string name;
  std::variant<std::string, double> value;
};

/// What a .vtp file holds, in our own types.
struct PolyData {
  std::vector<Vec3f> points;
  CellArray verts, lines, polys;
  std::vector<DataArray> point_data, cell_data;
  std::vector<FieldEntry> field_data;
};

/// The mesh's points and its original polygons (not the tracing triangles).
PolyData to_polydata(const Mesh& mesh);

/// Writes XML PolyData, binary appended, zlib compressed, through VTK's writer, to a
/// temporary file beside `path`, renamed into place on success. Throws InputError when the
/// folder does not exist, RunError when writing fails (no file is left behind).
void write_vtp(const std::filesystem::path& path, const PolyData& data);

/// Reads a .vtp back through VTK's reader (tests, and `render` of a result). Throws InputError.
PolyData read_vtp(const std::filesystem::path& path);

/// Piece `piece` of `pieces` of `whole` (polygons only): its polygons [k·P/n, (k+1)·P/n) and the
/// points they use, with points [k·V/n, (k+1)·V/n) so that every point is in some piece, renumbered
/// in index order; point and cell data cut to match, field data kept, and two arrays more that
/// say where each came from: point data VertexId, cell data PolygonId (int32, index in `whole`).
PolyData polydata_piece(const PolyData& whole, std::size_t piece, std::size_t pieces);
/// The file of piece k of `pvtp`: OUT_k.vtp beside OUT.pvtp.
std::filesystem::path piece_path(const std::filesystem::path& pvtp, std::size_t piece);
/// Writes the .pvtp index (atomically) of `pieces` pieces at piece_path(path, k), whose arrays are
/// those of `like` (any piece): ParaView opens it as one dataset.
void write_pvtp(const std::filesystem::path& path, const PolyData& like, std::size_t pieces);

/// Writes the mesh's points and original polygons as .ply, .obj or .off through OpenMesh,
/// atomically (write_atomically). When `value` is given (one per vertex, in [0, 1]) it becomes
/// the grey vertex colour, and in PLY also a float vertex property named `value_name`, so DCC
/// tools (Blender, MeshLab) can use it. Throws InputError for another extension or a missing
/// folder, RunError when writing fails.
void write_mesh(const std::filesystem::path& path, const Mesh& mesh, std::span<const float> value = {},
                const std::string& value_name = "ambient_occlusion");

/// Throws InputError when `path` cannot name an output file: it names a folder, or its folder
/// is missing or not a folder. (write_atomically checks this first; commands call it before
/// any work so a bad -o fails at once.)
void check_output_folder(const std::filesystem::path& path);

/// Runs write(tmp) for a temporary path in path's folder, then renames tmp to path.
/// On any exception the temporary file is removed and the exception propagates; an existing
/// file at `path` is untouched until the rename. Throws InputError when the folder is missing.
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& tmp)>& write);

/// Several outputs of one run replaced all together or not at all. While a group is alive,
/// write_atomically on this thread writes its temporary file as usual but leaves the rename to
/// commit(), which renames them in the order written; a group destroyed without commit() (a
/// later write failed, the run threw) removes them, so every earlier output stays as it was.
/// Groups nest (the innermost one collects).
class OutputGroup {
public:
  OutputGroup();
  ~OutputGroup();
  OutputGroup(const OutputGroup&) = delete;
  OutputGroup& operator=(const OutputGroup&) = delete;
  /// Renames every file written in the group into place; throws RunError when a rename fails.
  void commit();

  struct Pending;  ///< one written temporary and its target (private to atomic_file.cpp)

private:
  friend void write_atomically(const std::filesystem::path&, const std::function<void(const std::filesystem::path&)>&);
  OutputGroup* outer_;
  std::vector<std::unique_ptr<Pending>> pending_;
};

/// Removes every temporary file write_atomically is writing at this moment, in any thread.
/// Async-signal-safe (it reads preallocated memory and calls unlink(2) only), so a handler for
/// SIGINT/SIGTERM can call it before the process dies: an interrupted run then leaves neither
/// a partial output nor a temporary file (the quadvis CLI installs such a handler).
/// Afterwards, the writes in progress fail at their rename; call it only on the way out.
void remove_temporary_files() noexcept;

/// How many temporary files write_atomically is writing right now (for tests).
std::size_t temporary_files_being_written() noexcept;

}  // namespace quadvis::io
