#pragma once
// Private to openmesh_import.cpp: the PLY pre-check (see openmesh_import_scan.hpp for why).
//
// OpenMesh 9.0's PLY reader, as it behaves: it reads the elements in header order up to and
// including "face", and nothing after. It knows list properties only as the face's
// vertex_indices / vertex_index and texcoord; any other list it skips as if it were one scalar
// (misreading everything after it), and face properties declared before vertex_indices are
// forgotten while their data stays in the file. In binary files it finds the data by a fixed
// offset from the token before "end_header", which is one byte off when that line is a
// comment or ends in blanks. Binary coordinates must be float or double, colours anything but
// double. A list count that is negative or huge makes it allocate without end, and a header
// number it cannot read (the version, an element count) or a header without end_header makes
// it loop for ever, printing "Unsupported keyword" to omlog. This check
// refuses each of those with a message, and checks every number, count and index on the way.

#include "io/openmesh_import_scan.hpp"

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace quadvis::io::detail {

enum class PlyType { int8, uint8, int16, uint16, int32, uint32, float32, float64 };

inline std::optional<PlyType> ply_type(std::string_view name) {
  static constexpr std::array<std::pair<std::string_view, PlyType>, 16> kNames{{
      {"char", PlyType::int8},     {"int8", PlyType::int8},      {"uchar", PlyType::uint8},
      {"uint8", PlyType::uint8},   {"short", PlyType::int16},    {"int16", PlyType::int16},
      {"ushort", PlyType::uint16}, {"uint16", PlyType::uint16},  {"int", PlyType::int32},
      {"int32", PlyType::int32},   {"uint", PlyType::uint32},    {"uint32", PlyType::uint32},
      {"float", PlyType::float32}, {"float32", PlyType::float32}, {"double", PlyType::float64},
      {"float64", PlyType::float64},
  }};
  for (const auto& [n, t] : kNames)
    if (n == name) return t;
  return std::nullopt;
}

constexpr std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::int8: case PlyType::uint8: return 1;
    case PlyType::int16: case PlyType::uint16: return 2;
    case PlyType::int32: case PlyType::uint32: case PlyType::float32: return 4;
    case PlyType::float64: return 8;
  }
  return 0;
}
constexpr bool ply_is_float(PlyType t) { return t == PlyType::float32 || t == PlyType::float64; }

/// A binary value of type t at p, widened to double (exact for every PLY type).
inline double ply_load(PlyType t, const char* p, bool big_endian) {
  switch (t) {
    case PlyType::int8: return load<std::int8_t>(p, big_endian);
    case PlyType::uint8: return load<std::uint8_t>(p, big_endian);
    case PlyType::int16: return load<std::int16_t>(p, big_endian);
    case PlyType::uint16: return load<std::uint16_t>(p, big_endian);
    case PlyType::int32: return load<std::int32_t>(p, big_endian);
    case PlyType::uint32: return load<std::uint32_t>(p, big_endian);
    case PlyType::float32: return load<float>(p, big_endian);
    case PlyType::float64: return load<double>(p, big_endian);
  }
  return 0;
}

/// What OpenMesh's reader does with a property (it decides by element and property name).
enum class PlyRole { other, coordinate, normal, texcoord, colour, texnumber, vertex_indices, texcoord_list };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::float32;
  bool list = false;
  PlyType count_type = PlyType::uint8;
  PlyRole role = PlyRole::other;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  std::size_t line = 0;
};

inline PlyRole ply_role(std::string_view element, std::string_view name, bool list) {
  if (element == "vertex" && !list) {
    if (name == "x" || name == "y" || name == "z") return PlyRole::coordinate;
    if (name == "nx" || name == "ny" || name == "nz") return PlyRole::normal;
    if (name == "u" || name == "v" || name == "s" || name == "t") return PlyRole::texcoord;
    for (const std::string_view c : {"red", "green", "blue", "alpha", "diffuse_red", "diffuse_green", "diffuse_blue"})
      if (name == c) return PlyRole::colour;
  }
  if (element == "face") {
    if (list && (name == "vertex_indices" || name == "vertex_index")) return PlyRole::vertex_indices;
    if (list && name == "texcoord") return PlyRole::texcoord_list;
    if (!list && name == "texnumber") return PlyRole::texnumber;
    if (!list)
      for (const std::string_view c : {"red", "green", "blue", "alpha"})
        if (name == c) return PlyRole::colour;
  }
  return PlyRole::other;
}

/// The header, checked against what OpenMesh's reader can follow; returns the elements it reads.
struct PlyHeader {
  enum class Format { ascii, binary_le, binary_be } format = Format::ascii;
  std::vector<PlyElement> elements;  ///< those OpenMesh reads: up to and including "face"
  std::size_t data_offset = 0;       ///< first byte after the end_header line
  std::size_t data_line = 0;         ///< line number of that byte
  std::uint64_t vertex_count = 0;
  std::uint64_t face_count = 0;      ///< 0 when there is no face element with vertex indices
};

inline PlyHeader parse_ply_header(const std::filesystem::path& file, const MappedFile& bytes) {
  PlyHeader h;
  TextCursor text(bytes.data(), bytes.data() + bytes.size());
  std::vector<std::string_view> tokens;
  std::vector<PlyElement> all;
  auto next_line = [&](std::size_t& line_no, std::string_view& raw) {
    line_no = text.line();
    raw = text.rest_of_line();
    split_tokens(raw, tokens);
  };
  std::size_t line_no = 0;
  std::string_view raw;
  next_line(line_no, raw);
  if (tokens.size() != 1 || (tokens[0] != "ply" && tokens[0] != "PLY")) fail_at(file, 1, "not a PLY file (the first line must be 'ply')");
  // OpenMesh reads the three words after "ply" as the format line, whatever they are.
  next_line(line_no, raw);
  if (tokens.size() != 3 || tokens[0] != "format") fail_at(file, line_no, "the line after 'ply' must be 'format <type> 1.0'");
  if (tokens[1] == "ascii") h.format = PlyHeader::Format::ascii;
  else if (tokens[1] == "binary_little_endian") h.format = PlyHeader::Format::binary_le;
  else if (tokens[1] == "binary_big_endian") h.format = PlyHeader::Format::binary_be;
  else fail_at(file, line_no, "unsupported PLY format " + quote_token(tokens[1]));
  // OpenMesh reads the version as a float and, should that fail, loops for ever on the header.
  float version = 0;
  if (parse_float(tokens[2], version) != FloatToken::ok)
    fail_at(file, line_no, "malformed PLY version " + quote_token(tokens[2]));
  const bool binary = h.format != PlyHeader::Format::ascii;

  bool previous_is_data_line = true;  // element/property/format: OpenMesh's offset works after these
  std::string_view previous_raw = raw;
  for (;;) {
    if (text.at_end()) fail(file, "truncated: the PLY header has no end_header line");
    next_line(line_no, raw);
    if (tokens.empty()) {
      previous_is_data_line = false;
      previous_raw = raw;
      continue;
    }
    const std::string_view key = tokens[0];
    if (key == "end_header") {
      if (tokens.size() != 1) fail_at(file, line_no, "unexpected text after end_header");
      if (binary) {
        // OpenMesh skips exactly "\nend_header\n" (or the CRLF form) after the previous line's
        // last word; anything else shifts every binary value it reads.
        const bool crlf = !raw.empty() && raw.back() == '\r';
        const bool previous_crlf = !previous_raw.empty() && previous_raw.back() == '\r';
        std::string_view prev = previous_raw;
        if (previous_crlf) prev.remove_suffix(1);
        if (!previous_is_data_line || raw != (crlf ? "end_header\r" : "end_header") || crlf != previous_crlf ||
            prev.empty() || is_space(prev.back()))
          fail_at(file, line_no,
                  "unsupported by OpenMesh's PLY reader: in a binary PLY the line before end_header must be an "
                  "element or property line without trailing blanks, and end_header must stand alone "
                  "(otherwise it reads the data one byte off)");
      }
      break;
    }
    if (key == "comment" || key == "obj_info") {
      // OpenMesh skips a comment with getline but reads obj_info word by word as keywords.
      if (key == "obj_info")
        for (const std::string_view w : tokens)
          if (w == "element" || w == "property" || w == "comment" || w == "end_header")
            fail_at(file, line_no, "unsupported obj_info line (OpenMesh reads its words as header keywords)");
      previous_is_data_line = false;
      previous_raw = raw;
      continue;
    }
    if (key == "element") {
      std::int64_t count = 0;
      if (tokens.size() != 3 || !parse_integer(tokens[2], count) || count < 0 || count > 0xffffffffLL)
        fail_at(file, line_no, "malformed element line (expected 'element <name> <count>')");
      PlyElement e;
      e.name = std::string(tokens[1]);
      e.count = static_cast<std::uint64_t>(count);
      e.line = line_no;
      for (const PlyElement& other : all)
        if ((e.name == "vertex" || e.name == "face") && other.name == e.name)
          fail_at(file, line_no, "a second '" + e.name + "' element");
      all.push_back(std::move(e));
    } else if (key == "property") {
      if (all.empty()) fail_at(file, line_no, "property before any element");
      PlyElement& e = all.back();
      PlyProperty p;
      if (tokens.size() >= 2 && tokens[1] == "list") {
        if (tokens.size() != 5) fail_at(file, line_no, "malformed list property (expected 'property list <count type> <type> <name>')");
        const auto ct = ply_type(tokens[2]);
        if (tokens[2] != "uchar" && tokens[2] != "uint8" && tokens[2] != "uint16" && tokens[2] != "int")
          fail_at(file, line_no, "list count type " + quote_token(tokens[2]) +
                                     " is not read by OpenMesh's PLY reader (it reads uchar, uint8, uint16 or int)");
        const auto it = ply_type(tokens[3]);
        if (!it) fail_at(file, line_no, "unknown property type " + quote_token(tokens[3]));
        p.list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(tokens[4]);
      } else {
        if (tokens.size() != 3) fail_at(file, line_no, "malformed property line (expected 'property <type> <name>')");
        // OpenMesh accepts "<type> <name>" and "<name> <type>".
        auto t = ply_type(tokens[1]);
        p.name = std::string(tokens[2]);
        if (!t) {
          t = ply_type(tokens[2]);
          p.name = std::string(tokens[1]);
        }
        if (!t) fail_at(file, line_no, "unknown property type in " + quote_token(raw));
        p.type = *t;
      }
      p.role = ply_role(e.name, p.name, p.list);
      if (p.role == PlyRole::vertex_indices && !e.properties.empty())
        fail_at(file, line_no, "unsupported by OpenMesh's PLY reader: face property '" + e.properties.front().name +
                                   "' before vertex_indices (it forgets it and misreads the faces)");
      if (p.role == PlyRole::vertex_indices && ply_is_float(p.type))
        fail_at(file, line_no, "vertex indices of type " + quote_token(tokens[3]) + " (must be an integer type)");
      if (p.role == PlyRole::texnumber && ply_is_float(p.type))
        fail_at(file, line_no, "unsupported by OpenMesh's PLY reader: texnumber of a floating-point type");
      if (p.role == PlyRole::colour && p.type == PlyType::float64)
        fail_at(file, line_no, "unsupported by OpenMesh's PLY reader: colour property '" + p.name + "' of type double");
      if (binary && (p.role == PlyRole::coordinate || p.role == PlyRole::normal || p.role == PlyRole::texcoord) &&
          !ply_is_float(p.type))
        fail_at(file, line_no, "unsupported by OpenMesh's PLY reader: binary vertex property '" + p.name +
                                   "' of an integer type (it reads float or double only)");
      e.properties.push_back(std::move(p));
    } else {
      fail_at(file, line_no, "unknown PLY header line " + quote_token(raw));
    }
    previous_is_data_line = true;
    previous_raw = raw;
  }
  h.data_offset = static_cast<std::size_t>(text.position() - bytes.data());
  h.data_line = text.line();

  // Keep what OpenMesh reads (up to the face element), and check it can follow all of it.
  bool has_vertex = false;
  for (PlyElement& e : all) {
    for (const PlyProperty& p : e.properties)
      if (p.list && p.role != PlyRole::vertex_indices && p.role != PlyRole::texcoord_list)
        fail_at(file, e.line, "unsupported by OpenMesh's PLY reader: list property '" + p.name + "' in element '" +
                                  e.name + "' (it cannot skip it)");
    if (e.name == "vertex") {
      has_vertex = true;
      h.vertex_count = e.count;
      for (const std::string_view axis : {"x", "y", "z"}) {
        std::size_t n = 0;
        for (const PlyProperty& p : e.properties) n += p.name == axis;
        if (n != 1) fail_at(file, e.line, "the vertex element must have exactly one property '" + std::string(axis) + "'");
      }
    }
    const bool is_face = e.name == "face";
    if (is_face)
      for (const PlyProperty& p : e.properties)
        if (p.role == PlyRole::vertex_indices) h.face_count = e.count;
    h.elements.push_back(std::move(e));
    if (is_face) break;
  }
  if (!has_vertex) fail(file, "the PLY header declares no vertex element (before the faces)");
  if (h.vertex_count > kMaxVertices) fail(file, "too many vertices (" + std::to_string(h.vertex_count) + ")");
  return h;
}

/// Truncation message for element e after `found` complete items.
[[noreturn]] inline void fail_ply_truncated(const std::filesystem::path& file, const PlyElement& e, std::uint64_t found) {
  if (e.name == "vertex" || e.name == "face") fail_truncated(file, e.count, found, e.name);
  fail(file, "truncated: header declares " + std::to_string(e.count) + " '" + e.name + "' elements, file has " +
                 std::to_string(found));
}

inline std::string ply_item(const PlyElement& e, std::uint64_t i) { return e.name + " " + std::to_string(i); }

/// A value of a property that is not finite: coordinates and normals are named as such.
inline std::string ply_non_finite(const PlyElement& e, std::uint64_t i, const PlyProperty& p) {
  const char* what = p.role == PlyRole::coordinate ? "coordinate" : (p.role == PlyRole::normal ? "normal" : "value");
  return ply_item(e, i) + " has a non-finite " + what + (p.role == PlyRole::other ? " ('" + p.name + "')" : "");
}

inline void check_ply_face_size(const std::filesystem::path& file, std::optional<std::size_t> line, const PlyElement& e,
                                std::uint64_t i, std::int64_t n) {
  if (n >= 3) return;
  const std::string msg = n < 0 ? ply_item(e, i) + ": negative vertex count " + std::to_string(n)
                                : ply_item(e, i) + " has " + plural(static_cast<std::uint64_t>(n), "vertex") +
                                      " (a face needs at least 3)";
  if (line) fail_at(file, *line, msg);
  fail(file, msg);
}

inline std::string ply_bad_index(const PlyElement& e, std::uint64_t i, std::int64_t idx, std::uint64_t nv) {
  return ply_item(e, i) + " refers to vertex " + std::to_string(idx) + ", mesh has " + plural(nv, "vertex");
}

/// Returns the corners of the faces (the vertex_indices lists together).
inline std::uint64_t walk_ply_binary(const std::filesystem::path& file, const MappedFile& bytes, const PlyHeader& h) {
  std::uint64_t corners = 0;
  const bool be = h.format == PlyHeader::Format::binary_be;
  const char* p = bytes.data() + h.data_offset;
  const char* end = bytes.data() + bytes.size();
  for (const PlyElement& e : h.elements) {
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const PlyProperty& prop : e.properties) {
        const std::size_t size = ply_size(prop.type);
        if (!prop.list) {
          if (static_cast<std::size_t>(end - p) < size) fail_ply_truncated(file, e, i);
          if (ply_is_float(prop.type) && !std::isfinite(ply_load(prop.type, p, be))) fail(file, ply_non_finite(e, i, prop));
          p += size;
          continue;
        }
        const std::size_t count_size = ply_size(prop.count_type);
        if (static_cast<std::size_t>(end - p) < count_size) fail_ply_truncated(file, e, i);
        const auto n = static_cast<std::int64_t>(ply_load(prop.count_type, p, be));
        p += count_size;
        if (prop.role == PlyRole::vertex_indices) check_ply_face_size(file, std::nullopt, e, i, n);
        if (prop.role == PlyRole::vertex_indices) corners += static_cast<std::uint64_t>(n);
        if (n < 0) fail(file, ply_item(e, i) + ": negative list length " + std::to_string(n));
        if (static_cast<std::size_t>(end - p) / size < static_cast<std::uint64_t>(n)) fail_ply_truncated(file, e, i);
        for (std::int64_t k = 0; k < n; ++k, p += size) {
          const double v = ply_load(prop.type, p, be);
          if (prop.role == PlyRole::vertex_indices && (v < 0 || v >= static_cast<double>(h.vertex_count)))
            fail(file, ply_bad_index(e, i, static_cast<std::int64_t>(v), h.vertex_count));
          if (!std::isfinite(v)) fail(file, ply_non_finite(e, i, prop));
        }
      }
    }
  }
  return corners;
}

/// Returns the corners of the faces (the vertex_indices lists together).
inline std::uint64_t walk_ply_ascii(const std::filesystem::path& file, const MappedFile& bytes, const PlyHeader& h) {
  std::uint64_t corners = 0;
  TextCursor text(bytes.data() + h.data_offset, bytes.data() + bytes.size());
  const std::size_t line0 = h.data_line - 1;
  auto line = [&] { return line0 + text.token_line(); };
  // Every value is read with iostream >> (int or float by type): each must be a whole number
  // of that kind, or the reader goes on with stale values.
  auto value = [&](const PlyElement& e, std::uint64_t i, const PlyProperty& prop, PlyType type) -> double {
    const std::string_view t = text.token();
    if (t.empty()) fail_ply_truncated(file, e, i);
    if (!ply_is_float(type)) {
      std::int64_t n = 0;
      if (!parse_integer(t, n)) fail_at(file, line(), ply_item(e, i) + ": expected an integer, got " + quote_token(t));
      return static_cast<double>(n);
    }
    float x = 0;
    const FloatToken r = parse_float(t, x);
    if (r == FloatToken::not_a_number) fail_at(file, line(), ply_item(e, i) + ": expected a number, got " + quote_token(t));
    if (r == FloatToken::non_finite) fail_at(file, line(), ply_non_finite(e, i, prop) + " (" + quote_token(t) + ")");
    return x;
  };
  for (const PlyElement& e : h.elements) {
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const PlyProperty& prop : e.properties) {
        if (!prop.list) {
          value(e, i, prop, prop.type);
          continue;
        }
        const auto n = static_cast<std::int64_t>(value(e, i, prop, prop.count_type));
        if (prop.role == PlyRole::vertex_indices) check_ply_face_size(file, line(), e, i, n);
        if (prop.role == PlyRole::vertex_indices) corners += static_cast<std::uint64_t>(n);
        if (n < 0) fail_at(file, line(), ply_item(e, i) + ": negative list length " + std::to_string(n));
        for (std::int64_t k = 0; k < n; ++k) {
          const double v = value(e, i, prop, prop.type);
          if (prop.role == PlyRole::vertex_indices && (v < 0 || v >= static_cast<double>(h.vertex_count)))
            fail_at(file, line(), ply_bad_index(e, i, static_cast<std::int64_t>(v), h.vertex_count));
        }
      }
    }
  }
  return corners;
}

/// The PLY pre-check: header, then every value OpenMesh's reader will read.
inline FileScan scan_ply(const std::filesystem::path& file, const MappedFile& bytes) {
  const PlyHeader h = parse_ply_header(file, bytes);
  FileScan scan;
  scan.corners = h.format == PlyHeader::Format::ascii ? walk_ply_ascii(file, bytes, h) : walk_ply_binary(file, bytes, h);
  scan.normals = false;
  for (const PlyElement& e : h.elements)
    for (const PlyProperty& p : e.properties) scan.normals = scan.normals || p.role == PlyRole::normal;
  scan.binary = h.format != PlyHeader::Format::ascii;
  scan.vertices = h.vertex_count;
  scan.faces = h.face_count;
  return scan;
}

}  // namespace quadvis::io::detail
