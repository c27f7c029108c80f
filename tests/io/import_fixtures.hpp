#pragma once
// Fixtures for the import tests: files written at test time into a temporary folder (no binary
// fixture is committed), byte builders for the binary formats, and checks shared by the tests.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/mesh.hpp>

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace quadvis::test {

/// A fresh folder under the system's temporary folder, removed with its contents at the end.
class TempDir {
public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "quadvis-import-XXXXXX").string();
    if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  /// Writes `bytes` (text or binary, as is) to a file of that name; returns its path.
  std::filesystem::path write(const std::string& name, std::string_view bytes) const {
    const std::filesystem::path p = path_ / name;
    std::ofstream out(p, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write " + p.string());
    return p;
  }

private:
  std::filesystem::path path_;
};

/// Builds binary file contents value by value, little-endian unless big() was called.
class Bytes {
public:
  Bytes& big() {
    big_ = true;
    return *this;
  }
  Bytes& text(std::string_view s) {
    data_.append(s);
    return *this;
  }
  template <class T>
  Bytes& put(T v) {
    char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    if (big_ != (std::endian::native == std::endian::big))
      for (std::size_t i = 0; i < sizeof v / 2; ++i) std::swap(b[i], b[sizeof v - 1 - i]);
    data_.append(b, sizeof v);
    return *this;
  }
  Bytes& f32(float v) { return put(v); }
  Bytes& f64(double v) { return put(v); }
  Bytes& i32(std::int32_t v) { return put(v); }
  Bytes& u32(std::uint32_t v) { return put(v); }
  Bytes& u16(std::uint16_t v) { return put(v); }
  Bytes& u8(std::uint8_t v) { return put(v); }
  Bytes& vec(Vec3f p) { return f32(p.x).f32(p.y).f32(p.z); }
  const std::string& str() const { return data_; }
  operator std::string_view() const { return data_; }

private:
  std::string data_;
  bool big_ = false;
};

using Corners = std::array<Vec3f, 3>;

/// A binary STL of the given triangles (normals zero, as many exporters write them).
inline std::string binary_stl(const std::vector<Corners>& triangles) {
  Bytes b;
  b.text(std::string(80, ' ')).u32(static_cast<std::uint32_t>(triangles.size()));
  for (const Corners& t : triangles) b.vec({}).vec(t[0]).vec(t[1]).vec(t[2]).u16(0);
  return b.str();
}

/// An ascii STL of the given triangles.
inline std::string ascii_stl(const std::vector<Corners>& triangles) {
  std::string s = "solid test\n";
  for (const Corners& t : triangles) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (const Vec3f& p : t)
      s += "      vertex " + std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid test\n";
}

/// The regular tetrahedron-like closed mesh used throughout: 4 vertices, 4 outward triangles.
inline const std::vector<Vec3f>& tetra_positions() {
  static const std::vector<Vec3f> p{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  return p;
}
inline const std::vector<Triangle>& tetra_faces() {
  static const std::vector<Triangle> f{{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return f;
}
inline std::vector<Corners> tetra_corners() {
  std::vector<Corners> out;
  for (const Triangle& t : tetra_faces())
    out.push_back({tetra_positions()[t[0]], tetra_positions()[t[1]], tetra_positions()[t[2]]});
  return out;
}

/// Polygon k of the mesh as a vector (for EXPECT_EQ).
inline std::vector<std::uint32_t> polygon(const Mesh& m, std::size_t k) {
  return {m.polygon_indices.begin() + m.polygon_offsets[k], m.polygon_indices.begin() + m.polygon_offsets[k + 1]};
}

/// The message read_mesh throws as InputError for `file`; a test failure when it does not throw.
inline std::string import_error(const std::filesystem::path& file) {
  try {
    (void)io::read_mesh(file);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << file << " was read without an error";
  return {};
}

/// Asserts read_mesh refuses the file with a message containing `expected`.
#define EXPECT_IMPORT_ERROR(file, expected)                                                   \
  do {                                                                                       \
    const std::string message_ = ::quadvis::test::import_error(file);                        \
    EXPECT_NE(message_.find(expected), std::string::npos)                                    \
        << "message: " << message_ << "\nexpected to contain: " << (expected);               \
  } while (0)

/// The invariants mesh.hpp promises every layer, checked on an imported mesh.
inline void expect_mesh_invariants(const Mesh& m) {
  ASSERT_EQ(m.triangle_polygon.size(), m.triangles.size());
  ASSERT_FALSE(m.polygon_offsets.empty());
  EXPECT_EQ(m.polygon_offsets.front(), 0u);
  EXPECT_EQ(m.polygon_offsets.back(), m.polygon_indices.size());
  for (const Vec3f& p : m.positions) ASSERT_TRUE(is_finite(p));
  for (const std::uint32_t i : m.polygon_indices) ASSERT_LT(i, m.vertex_count());
  for (const Triangle& t : m.triangles)
    for (const std::uint32_t i : t) ASSERT_LT(i, m.vertex_count());
  for (std::size_t k = 0; k + 1 < m.polygon_offsets.size(); ++k)
    ASSERT_GE(m.polygon_offsets[k + 1] - m.polygon_offsets[k], 3u);
  if (!m.normals.empty()) {
    EXPECT_EQ(m.normals.size(), m.vertex_count());
  }
}

}  // namespace quadvis::test
