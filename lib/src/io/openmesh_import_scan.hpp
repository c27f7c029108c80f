#pragma once
// Private to openmesh_import.cpp: pre-checks that walk a mesh file the way OpenMesh's reader
// for its format will, before that reader runs.
//
// Why: OpenMesh 9.0's readers do not check their input. On a malformed number they go on with
// stale or uninitialised values (OFF, PLY ascii), on a truncated file they repeat the last face
// or stop early and still report success (OFF, PLY ascii, STL, OM), on a huge list count they
// allocate until the machine gives up (binary PLY and OFF), and some drop or alter faces of a
// valid file (OBJ removes repeated indices, STL drops triangles with coincident corners).
// Each pre-check below follows the reader's own grammar (what it reads as a token, a line or
// a byte) and throws InputError at the first thing the reader would get wrong, so the reader
// only ever sees files it reads correctly. Where the reader alters faces of a valid file, the
// pre-check keeps the faces as the file writes them (FileScan::faces_from_scan).

#include "io/openmesh_import_file.hpp"

#include <quadvis/vec3.hpp>

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace quadvis::io::detail {

/// What a pre-check learned about the file.
struct FileScan {
  std::size_t vertices = 0;  ///< vertex records the file holds (STL: distinct positions)
  std::size_t faces = 0;     ///< face records the file holds
  /// Polygon corners the faces hold in all, for the memory estimate (OM: from the header, an
  /// upper bound); face_indices.size() where the scan keeps the faces.
  std::uint64_t corners = 0;
  bool normals = true;       ///< the file may have vertex normals (false: it has none)
  bool binary = false;       ///< as the reader will take the file
  /// OBJ and STL: the faces as the file writes them, kept instead of what the reader delivers.
  bool faces_from_scan = false;
  std::vector<std::uint32_t> face_offsets{0};
  std::vector<std::uint32_t> face_indices;
  std::vector<Vec3f> positions;  ///< STL only: the merged positions, in order of first use

  void add_face(const std::uint32_t* indices, std::size_t count) {
    face_indices.insert(face_indices.end(), indices, indices + count);
    face_offsets.push_back(static_cast<std::uint32_t>(face_indices.size()));
  }
};

/// OpenMesh's handles are int: more than this many vertices cannot be addressed.
constexpr std::uint64_t kMaxVertices = 0x7fffffff;
/// The quad-BVH's child references keep a leaf flag in their top bit (bvh/wide_node.hpp,
/// kLeafBit) and the builder refuses 2^31 triangles or more (bvh/build_binned_sah.hpp
/// check_primitive_count, which gather_primitives applies to the mesh's); triangle ids are 32-bit with
/// kInvalid reserved. So a mesh may have at most 2^31 - 1 triangles after triangulation.
constexpr std::uint64_t kMaxTriangles = 0x7fffffff;
/// Mesh::polygon_offsets are 32-bit: the polygons' corners together must fit.
constexpr std::uint64_t kMaxCorners = 0xffffffff;

/// Refuses a mesh larger than quadvis's index types hold, before anything is built from it:
/// `corners` is the total of the polygons' vertex counts, `triangles` the count after
/// fan-triangulation (corners - 2 per polygon).
inline void check_mesh_size(const std::filesystem::path& file, std::uint64_t vertices, std::uint64_t triangles,
                            std::uint64_t corners) {
  if (vertices > kMaxVertices)
    fail(file, "too many vertices (" + std::to_string(vertices) + "; quadvis reads at most " +
                   std::to_string(kMaxVertices) + ")");
  if (triangles > kMaxTriangles)
    fail(file, "too many triangles for the quad-BVH (" + std::to_string(triangles) +
                   " after triangulating the polygons; it holds at most " + std::to_string(kMaxTriangles) + ")");
  if (corners > kMaxCorners)
    fail(file, "too many polygon corners (" + std::to_string(corners) + "; at most " + std::to_string(kMaxCorners) +
                   " in all)");
}

/// "1 vertex", "8 vertices", "2 faces".
inline std::string plural(std::uint64_t n, std::string_view word) {
  std::string w(word);
  if (n != 1) w = (w == "vertex") ? "vertices" : w + "s";
  return std::to_string(n) + " " + w;
}

[[noreturn]] inline void fail_truncated(const std::filesystem::path& file, std::uint64_t declared,
                                        std::uint64_t found, std::string_view what) {
  fail(file, "truncated: header declares " + plural(declared, what) + ", file has " + std::to_string(found));
}

/// Reads a little- or big-endian scalar of type T at p (no alignment needed).
template <class T>
T load(const char* p, bool big_endian) {
  T v;
  std::memcpy(&v, p, sizeof v);
  if (big_endian != (std::endian::native == std::endian::big)) {
    unsigned char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    for (std::size_t i = 0; i < sizeof v / 2; ++i) std::swap(b[i], b[sizeof v - 1 - i]);
    std::memcpy(&v, b, sizeof v);
  }
  return v;
}

/// Message for a coordinate token that is not a finite number.
[[noreturn]] inline void fail_coordinate(const std::filesystem::path& file, std::size_t line, FloatToken r,
                                         std::string_view element, std::string_view token) {
  if (r == FloatToken::non_finite)
    fail_at(file, line, std::string(element) + " has a non-finite coordinate (" + quote_token(token) + ")");
  std::string msg = std::string(element) + ": expected a coordinate, got " + quote_token(token);
  if (!token.empty() && token[0] == '#') msg += " (OpenMesh's reader does not allow comments here)";
  fail_at(file, line, msg);
}

// ---------------------------------------------------------------------------------------------
// OFF

/// OpenMesh's OFF reader: the first line is [ST][C][N]OFF [BINARY]; then (ascii) tokens, where
/// each vertex is 3 coordinates (+3 normal with N) and the rest of its line is skipped, and each
/// face is a count and that many indices, the rest of its line skipped only with C.
inline FileScan scan_off(const std::filesystem::path& file, const MappedFile& bytes) {
  FileScan scan;
  TextCursor text(bytes.data(), bytes.data() + bytes.size());
  std::string_view header = text.rest_of_line();
  if (!header.empty() && header.back() == '\r') header.remove_suffix(1);
  std::size_t i = 0;
  bool has_color = false, has_normal = false, has_texcoord = false;
  if (header.substr(i, 2) == "ST") has_texcoord = true, i += 2;
  if (header.substr(i, 1) == "C") has_color = true, ++i;
  if (header.substr(i, 1) == "N") has_normal = true, ++i;
  if (header.substr(i, 1) == "4" || header.substr(i, 1) == "n")
    fail_at(file, 1, "unsupported OFF variant " + quote_token(header) + ": OpenMesh reads 3-D vertices only");
  if (header.substr(i, 3) != "OFF")
    fail_at(file, 1, "not an OFF file (the first line must be OFF, NOFF, COFF or STOFF, got " + quote_token(header) + ")");
  const std::string_view after = header.substr(i + 3);
  // OpenMesh looks for BINARY one character after OFF, and reads the counts from line 2 on.
  scan.binary = after.size() >= 7 && after.substr(1, 6) == "BINARY";
  if (!scan.binary && after.find_first_not_of(" \t") != std::string_view::npos)
    fail_at(file, 1, "unexpected " + quote_token(after) + " after OFF (OpenMesh reads the counts from the next line)");

  if (scan.binary) {
    if (has_color || has_texcoord) fail_at(file, 1, "unsupported: binary OFF with colours or texture coordinates");
    // Binary OFF: little-endian int32 counts, float32 vertices, int32 face lists.
    const char* p = text.position();
    const char* end = bytes.data() + bytes.size();
    auto remaining = [&] { return static_cast<std::size_t>(end - p); };
    if (remaining() < 12) fail(file, "truncated: binary OFF ends before its vertex and face counts");
    const std::uint32_t nv = load<std::uint32_t>(p, false), nf = load<std::uint32_t>(p + 4, false);
    p += 12;
    if (nv > kMaxVertices) fail(file, "too many vertices (" + std::to_string(nv) + ")");
    const std::size_t vertex_bytes = has_normal ? 24 : 12;
    for (std::uint32_t v = 0; v < nv; ++v, p += vertex_bytes) {
      if (remaining() < vertex_bytes) fail_truncated(file, nv, v, "vertex");
      for (int k = 0; k < (has_normal ? 6 : 3); ++k)
        if (!std::isfinite(load<float>(p + 4 * k, false)))
          fail(file, "vertex " + std::to_string(v) + " has a non-finite " + (k < 3 ? "coordinate" : "normal"));
    }
    for (std::uint32_t f = 0; f < nf; ++f) {
      if (remaining() < 4) fail_truncated(file, nf, f, "face");
      const std::uint32_t n = load<std::uint32_t>(p, false);
      p += 4;
      if (n < 3) fail(file, "face " + std::to_string(f) + " has " + plural(n, "vertex") + " (a face needs at least 3)");
      if (remaining() / 4 < n) fail_truncated(file, nf, f, "face");
      scan.corners += n;
      for (std::uint32_t k = 0; k < n; ++k, p += 4) {
        const std::uint32_t idx = load<std::uint32_t>(p, false);
        if (idx >= nv)
          fail(file, "face " + std::to_string(f) + " refers to vertex " + std::to_string(static_cast<std::int32_t>(idx)) +
                         ", mesh has " + plural(nv, "vertex"));
      }
    }
    scan.vertices = nv;
    scan.faces = nf;
    scan.normals = has_normal;
    return scan;
  }

  std::int64_t counts[3] = {0, 0, 0};
  for (std::int64_t& n : counts) {
    const std::string_view t = text.token();
    if (t.empty()) fail(file, "truncated: no vertex, face and edge counts after the OFF line");
    if (!parse_integer(t, n) || n < 0)
      fail_at(file, text.token_line(), "expected the vertex, face and edge counts, got " + quote_token(t));
  }
  const std::int64_t nv = counts[0], nf = counts[1];
  if (static_cast<std::uint64_t>(nv) > kMaxVertices) fail(file, "too many vertices (" + std::to_string(nv) + ")");
  if (nf > 0xffffffffLL) fail(file, "too many faces (" + std::to_string(nf) + ")");

  for (std::int64_t v = 0; v < nv; ++v) {
    const std::string element = "vertex " + std::to_string(v);
    for (int k = 0; k < (has_normal ? 6 : 3); ++k) {
      const std::string_view t = text.token();
      if (t.empty()) fail_truncated(file, nv, v, "vertex");
      float x;
      const FloatToken r = parse_float(t, x);
      if (r != FloatToken::ok) {
        if (k >= 3 && r == FloatToken::non_finite)
          fail_at(file, text.token_line(), element + " has a non-finite normal (" + quote_token(t) + ")");
        fail_coordinate(file, text.token_line(), r, element, t);
      }
    }
    text.skip_line();  // colours and texture coordinates: OpenMesh reads them from the rest of the line
  }

  for (std::int64_t f = 0; f < nf; ++f) {
    const std::string element = "face " + std::to_string(f);
    std::string_view t = text.token();
    if (t.empty()) fail_truncated(file, nf, f, "face");
    std::int64_t n = 0;
    if (!parse_integer(t, n)) fail_at(file, text.token_line(), element + ": expected a vertex count, got " + quote_token(t));
    if (n < 3)
      fail_at(file, text.token_line(), element + " has " + plural(std::max<std::int64_t>(n, 0), "vertex") +
                                           " (a face needs at least 3)");
    scan.corners += static_cast<std::uint64_t>(n);
    for (std::int64_t k = 0; k < n; ++k) {
      t = text.token();
      if (t.empty()) fail_truncated(file, nf, f, "face");
      std::int64_t idx = 0;
      if (!parse_integer(t, idx))
        fail_at(file, text.token_line(), element + ": expected a vertex index, got " + quote_token(t));
      if (idx < 0 || idx >= nv)
        fail_at(file, text.token_line(),
                element + " refers to vertex " + std::to_string(idx) + ", mesh has " + plural(nv, "vertex"));
    }
    if (has_color)
      text.skip_line();
    else if (!text.line_is_blank_from_here())
      // Without C in the header OpenMesh reads the next value as the next face's count.
      fail_at(file, text.line(), element + " has more values than its " + std::to_string(n) +
                                     " vertex indices (OpenMesh reads face colours only with a COFF header)");
  }
  scan.vertices = static_cast<std::size_t>(nv);
  scan.faces = static_cast<std::size_t>(nf);
  scan.normals = has_normal;
  return scan;
}

// ---------------------------------------------------------------------------------------------
// OBJ

/// The tokens of one line (whitespace-separated), without allocation beyond the vector.
inline void split_tokens(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
}

/// OpenMesh's OBJ reader: lines; `v x y z` read as doubles (a line that fails is silently
/// skipped, shifting every later index), `vn`/`vt` likewise, `f` corners `v[/vt[/vn]]` with
/// negative indices relative to the vertices so far. It removes repeated indices from a face and
/// drops faces left with fewer than 3, so the faces are kept from this scan, as written.
inline FileScan scan_obj(const std::filesystem::path& file, const MappedFile& bytes) {
  FileScan scan;
  scan.faces_from_scan = true;
  TextCursor text(bytes.data(), bytes.data() + bytes.size());
  std::vector<std::string_view> tokens;
  std::vector<std::uint32_t> face;
  std::int64_t vertices = 0, normals = 0, max_index = 0, max_normal = 0;
  std::size_t max_index_line = 0, max_normal_line = 0;
  while (!text.at_end()) {
    const std::size_t line_no = text.line();
    split_tokens(text.rest_of_line(), tokens);
    if (tokens.empty() || tokens[0][0] == '#') continue;
    const std::string_view key = tokens[0];
    if (key == "v" || key == "vn") {
      const bool is_normal = key == "vn";
      const std::string element = is_normal ? "normal " + std::to_string(normals + 1) : "vertex " + std::to_string(vertices + 1);
      if (tokens.size() < 4) fail_at(file, line_no, element + ": expected 3 coordinates");
      for (int k = 1; k <= 3; ++k) {
        float x;
        const FloatToken r = parse_double_as_float(tokens[k], x);
        if (r != FloatToken::ok) fail_coordinate(file, line_no, r, element, tokens[k]);
      }
      ++(is_normal ? normals : vertices);
    } else if (key == "vt") {
      // OpenMesh gives up on the whole file when a texture coordinate does not parse.
      float x;
      if (tokens.size() < 3 || parse_double_as_float(tokens[1], x) != FloatToken::ok ||
          parse_double_as_float(tokens[2], x) != FloatToken::ok)
        fail_at(file, line_no, "texture coordinate: expected 2 numbers");
    } else if (key == "f") {
      face.clear();
      for (std::size_t k = 1; k < tokens.size(); ++k) {
        const std::string_view corner = tokens[k];
        if (corner[0] == '#') break;  // the reader ignores what does not parse at the end of a line
        const std::size_t slash = corner.find('/');
        const std::string_view v = corner.substr(0, slash);
        std::int64_t idx = 0;
        if (v.empty()) fail_at(file, line_no, "face corner " + quote_token(corner) + " has no vertex index");
        if (!parse_integer(v, idx)) fail_at(file, line_no, "face: expected a vertex index, got " + quote_token(corner));
        // The other components (texture coordinate, normal) are read without a check too, and
        // a normal index out of range leaves that corner without a normal: check the normal's.
        int component = 1;
        for (std::size_t s = slash; s != std::string_view::npos; ++component) {
          const std::size_t next = corner.find('/', s + 1);
          const std::string_view part = corner.substr(s + 1, next == std::string_view::npos ? next : next - s - 1);
          std::int64_t n = 0;
          if (!part.empty() && !parse_integer(part, n))
            fail_at(file, line_no, "face: expected an index, got " + quote_token(corner));
          if (!part.empty() && component == 2) {
            if (n == 0 || -n > normals)
              fail_at(file, line_no, "face refers to normal " + std::to_string(n) + ", file has " +
                                         plural(normals, "normal") + " before this line");
            if (n > max_normal) max_normal = n, max_normal_line = line_no;  // may refer forward
          }
          s = next;
        }
        if (idx == 0) fail_at(file, line_no, "face refers to vertex 0 (OBJ counts vertices from 1)");
        if (idx < 0) {
          if (-idx > vertices)
            fail_at(file, line_no, "face refers to vertex " + std::to_string(idx) + ", file has " +
                                       plural(vertices, "vertex") + " before this line");
          idx = vertices + idx + 1;
        } else if (idx > max_index) {
          max_index = idx;  // positive indices may refer forward: checked at the end
          max_index_line = line_no;
        }
        if (idx > static_cast<std::int64_t>(kMaxVertices)) fail_at(file, line_no, "vertex index " + std::to_string(idx) + " is too large");
        face.push_back(static_cast<std::uint32_t>(idx - 1));
      }
      if (face.size() < 3)
        fail_at(file, line_no, "face has " + plural(face.size(), "vertex") + " (a face needs at least 3)");
      scan.add_face(face.data(), face.size());
    }
  }
  if (max_index > vertices)
    fail_at(file, max_index_line,
            "face refers to vertex " + std::to_string(max_index) + ", file has " + plural(vertices, "vertex"));
  if (static_cast<std::uint64_t>(vertices) > kMaxVertices) fail(file, "too many vertices (" + std::to_string(vertices) + ")");
  if (max_normal > normals)
    fail_at(file, max_normal_line,
            "face refers to normal " + std::to_string(max_normal) + ", file has " + plural(normals, "normal"));
  scan.vertices = static_cast<std::size_t>(vertices);
  scan.faces = scan.face_offsets.size() - 1;
  scan.corners = scan.face_indices.size();
  return scan;
}

// ---------------------------------------------------------------------------------------------
// STL

/// Merges exactly equal positions (as == compares floats, so -0 and +0 merge) into shared
/// vertices, numbered in order of first use: the same order OpenMesh's STL reader produces.
class PositionMerger {
public:
  std::uint32_t index_of(Vec3f p, std::vector<Vec3f>& positions) {
    for (float* c : {&p.x, &p.y, &p.z})
      if (*c == 0) *c = 0.0f;  // one key for -0 and +0
    if (2 * (positions.size() + 1) > slots_.size()) grow(positions);
    for (std::size_t h = hash(p) & mask_;; h = (h + 1) & mask_) {
      const std::uint32_t slot = slots_[h];
      if (slot == kEmpty) {
        slots_[h] = static_cast<std::uint32_t>(positions.size());
        positions.push_back(p);
        return slots_[h];
      }
      if (positions[slot] == p) return slot;
    }
  }

private:
  static constexpr std::uint32_t kEmpty = UINT32_MAX;
  static std::size_t hash(Vec3f p) {
    std::uint64_t h = 0x9e3779b97f4a7c15ull;
    for (const float c : {p.x, p.y, p.z}) h = (h ^ std::bit_cast<std::uint32_t>(c)) * 0xff51afd7ed558ccdull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
  void grow(const std::vector<Vec3f>& positions) {
    slots_.assign(std::max<std::size_t>(1024, 2 * slots_.size()), kEmpty);
    mask_ = slots_.size() - 1;
    for (std::uint32_t i = 0; i < positions.size(); ++i) {
      std::size_t h = hash(positions[i]) & mask_;
      while (slots_[h] != kEmpty) h = (h + 1) & mask_;
      slots_[h] = i;
    }
  }
  std::vector<std::uint32_t> slots_;
  std::size_t mask_ = 0;
};

/// Lower-case copy of a short ASCII token, for keyword comparisons.
inline std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
  return out;
}

/// OpenMesh's STL reader calls a file binary exactly when its size is 84 + 50 × the count at
/// byte 80, else ascii. Ascii: any line containing "outer" starts a triangle whose corners are
/// the next three lines, each "<word> x y z". It merges positions (std::map, FLT_MIN tolerance)
/// and drops triangles with coincident corners, and reads NaN into that map: so triangles are
/// kept from this scan and merged here. Binary files whose size does not match, or whose header
/// starts with "solid" but holds binary bytes, are reported instead of read as ascii garbage.
inline FileScan scan_stl(const std::filesystem::path& file, const MappedFile& bytes) {
  FileScan scan;
  scan.faces_from_scan = true;
  const std::size_t size = bytes.size();
  const char* data = bytes.data();
  const std::uint64_t declared = size >= 84 ? load<std::uint32_t>(data + 80, false) : 0;
  scan.binary = size >= 84 && 84 + 50 * declared == size;
  PositionMerger merger;
  std::uint32_t corners[3];

  if (!scan.binary) {
    const std::string_view head = bytes.bytes().substr(0, 1024);
    const bool looks_ascii = lower(head.substr(0, 5)) == "solid" && head.find('\0') == std::string_view::npos;
    if (!looks_ascii) {
      if (size < 84) fail(file, "truncated: a binary STL needs an 84-byte header, file has " + plural(size, "byte"));
      if (size < 84 + 50 * declared) fail_truncated(file, declared, (size - 84) / 50, "triangle");
      fail(file, "malformed: header declares " + plural(declared, "triangle") + " (" + std::to_string(84 + 50 * declared) +
                     " bytes), file has " + plural(size, "byte"));
    }
    TextCursor text(data, data + size);
    std::vector<std::string_view> tokens;
    std::size_t triangles = 0;
    bool ended = false;  // an endsolid line after the last triangle: the file is complete
    while (!text.at_end()) {
      const std::string_view line = text.rest_of_line();
      if (line.find("endsolid") != std::string_view::npos) ended = true;
      if (line.find("outer") == std::string_view::npos && line.find("OUTER") == std::string_view::npos) continue;
      const std::string element = "triangle " + std::to_string(triangles);
      for (int k = 0; k < 3; ++k) {
        if (text.at_end()) fail(file, "truncated: " + element + " has " + plural(k, "vertex") + " of 3");
        const std::size_t line_no = text.line();
        split_tokens(text.rest_of_line(), tokens);
        if (tokens.size() < 4 || lower(tokens[0]) != "vertex")
          fail_at(file, line_no, "expected 'vertex x y z' (corner " + std::to_string(k) + " of " + element + ")");
        Vec3f p;
        for (int c = 0; c < 3; ++c) {
          const FloatToken r = parse_float(tokens[1 + c], p[c]);
          if (r != FloatToken::ok) fail_coordinate(file, line_no, r, element, tokens[1 + c]);
        }
        corners[k] = merger.index_of(p, scan.positions);
      }
      scan.add_face(corners, 3);
      ++triangles;
      ended = false;
    }
    if (triangles > 0 && !ended) fail(file, "truncated: no 'endsolid' after " + plural(triangles, "triangle"));
  } else {
    // 80-byte header, uint32 count, then per triangle: normal, 3 corners (float32 × 3 each), uint16.
    for (std::uint64_t t = 0; t < declared; ++t) {
      const char* rec = data + 84 + 50 * t;
      for (int k = 0; k < 3; ++k) {
        Vec3f p;
        for (int c = 0; c < 3; ++c) p[c] = load<float>(rec + 12 + 12 * k + 4 * c, false);
        if (!is_finite(p)) fail(file, "triangle " + std::to_string(t) + " has a non-finite coordinate");
        corners[k] = merger.index_of(p, scan.positions);
      }
      scan.add_face(corners, 3);
    }
  }
  scan.vertices = scan.positions.size();
  scan.faces = scan.face_offsets.size() - 1;
  scan.corners = scan.face_indices.size();
  scan.normals = false;  // the reader never fills them in
  return scan;
}

// ---------------------------------------------------------------------------------------------
// OM

/// OpenMesh's own binary format: a 16-byte header ("OM", mesh kind T/Q/P, version byte, then
/// uint32 vertex, face and edge counts) and chunks. The chunks are checked by the importer as
/// they arrive (every handle bounds-checked); here only the header, for the counts.
inline FileScan scan_om(const std::filesystem::path& file, const MappedFile& bytes) {
  FileScan scan;
  scan.binary = true;
  const char* p = bytes.data();
  if (bytes.size() < 16 || p[0] != 'O' || p[1] != 'M' || (p[2] != 'T' && p[2] != 'Q' && p[2] != 'P'))
    fail(file, "not an OM file (no OpenMesh header)");
  scan.vertices = load<std::uint32_t>(p + 4, false);
  scan.faces = load<std::uint32_t>(p + 8, false);
  // Triangles (T) and quads (Q) by the mesh kind; a polygon mesh's corners are at most its
  // halfedges, two per edge (the uint32 at byte 12).
  scan.corners = p[2] == 'T' ? 3 * std::uint64_t(scan.faces)
                 : p[2] == 'Q' ? 4 * std::uint64_t(scan.faces)
                               : 2 * std::uint64_t(load<std::uint32_t>(p + 12, false));
  if (scan.vertices > kMaxVertices) fail(file, "too many vertices (" + std::to_string(scan.vertices) + ")");
  return scan;
}

}  // namespace quadvis::io::detail
