// Bodies of the fuzz targets (fuzz_targets.hpp). read_mesh and read_vtp take a path, so each run
// writes its bytes to a file of its own (in /dev/shm when there is one: no disk I/O per run).
#include "fuzz_targets.hpp"

#include "bvh/qbvh_impl.hpp"  // XxHash64: the qbvh target recomputes checksums

#include <quadvis/bvh.hpp>
#include <quadvis/bvh_file.hpp>
#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>
#include <variant>

namespace quadvis::fuzz {
namespace {

namespace fs = std::filesystem;

void require(bool ok, const std::string& what) {
  if (!ok) throw FuzzFailure(what);
}

/// The bytes as a file with the given extension, removed again by the destructor.
class InputFile {
public:
  InputFile(const std::uint8_t* data, std::size_t size, std::string_view extension) {
    static std::atomic<unsigned> counter{0};
    std::error_code ec;
    const fs::path folder = fs::is_directory("/dev/shm", ec) ? fs::path("/dev/shm") : fs::temp_directory_path();
    path_ = folder / ("quadvis-fuzz-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) +
                      std::string(extension));
    const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) throw std::runtime_error("fuzz: cannot create " + path_.string());
    for (std::size_t done = 0; done < size;) {
      const ssize_t n = ::write(fd, data + done, size - done);
      if (n <= 0) {
        ::close(fd);
        throw std::runtime_error("fuzz: cannot write " + path_.string());
      }
      done += static_cast<std::size_t>(n);
    }
    ::close(fd);
  }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  ~InputFile() { ::unlink(path_.c_str()); }
  const fs::path& path() const { return path_; }

private:
  fs::path path_;
};

void check_mesh_invariants(const Mesh& m) {
  const std::size_t nv = m.vertex_count(), nt = m.triangle_count(), np = m.polygon_count();
  require(np > 0, "an accepted mesh has no polygons");
  for (const Vec3f& p : m.positions) require(is_finite(p), "non-finite position accepted");
  require(m.triangle_polygon.size() == nt, "triangle_polygon size");
  for (std::size_t t = 0; t < nt; ++t) {
    for (const std::uint32_t v : m.triangles[t]) require(v < nv, "triangle index out of range");
    require(m.triangle_polygon[t] < np, "triangle_polygon out of range");
  }
  require(!m.polygon_offsets.empty() && m.polygon_offsets.front() == 0, "polygon_offsets must start at 0");
  for (std::size_t k = 0; k < np; ++k)
    require(m.polygon_offsets[k + 1] >= m.polygon_offsets[k] + 3, "polygon with fewer than 3 vertices");
  require(m.polygon_offsets.back() == m.polygon_indices.size(), "polygon_offsets do not end at the index count");
  for (const std::uint32_t v : m.polygon_indices) require(v < nv, "polygon index out of range");
  require(m.normals.empty() || m.normals.size() == nv, "normals are not one per vertex");
  for (const Vec3f& n : m.normals) require(is_finite(n), "non-finite normal accepted");
}

/// The scale the quadvis commands trace (tools/quadvis/common.hpp, check_traceable_scale, which
/// refuses the rest): coordinates within ±1e11 and a mesh at least 1e-12 across. Beyond it the
/// tracer's float products overflow or turn subnormal and its answers are not promised (a
/// finding of this target: regressions/mesh_ply/huge_coordinates_closest_hit_t_overflow.ply).
bool within_traceable_scale(const Mesh& m) {
  for (const Vec3f& p : m.positions)
    for (int k = 0; k < 3; ++k)
      if (std::fabs(double(p[k])) > 1e11) return false;
  const Aabb box = bounds(m);
  const double diagonal = length(to_double(box.hi) - to_double(box.lo));
  return diagonal == 0 || diagonal >= 1e-12;
}

/// Builds the quad-BVH over an accepted (small) mesh — at any finite coordinates, which must not
/// break the build — and, within the traceable scale, traces rays from its box's centre and from
/// its first vertices: answers must be well-formed, and the any-hit and closest-hit queries must
/// agree on whether a ray is blocked.
void trace_accepted_mesh(const Mesh& m) {
  if (m.triangle_count() > 20000) return;  // keep each run fast
  const auto bvh = Qbvh::build(m);
  if (!within_traceable_scale(m)) return;
  const Aabb box = bounds(m);
  const Vec3f centre = box.lo * 0.5f + box.hi * 0.5f;  // halves first: no overflow near float's max
  std::vector<Ray> rays;
  static const Vec3f kDirs[] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},   {0, -1, 0},  {0, 0, 1},  {0, 0, -1}, {1, 1, 1},
                                {-1, 1, 1}, {1, -1, 1}, {1, 1, -1},  {-1, -1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, -1}};
  for (const Vec3f& d : kDirs) rays.push_back(Ray{.origin = centre, .dir = d});
  for (std::uint32_t v = 0; v < m.vertex_count() && v < 16; ++v)
    for (int k = 0; k < 3; ++k)
      rays.push_back(Ray{.origin = m.positions[v], .dir = kDirs[6 + 3 * (v % 2) + k], .skip_vertex = v});
  std::vector<Hit> hits(rays.size());
  std::vector<std::uint8_t> blocked(rays.size());
  bvh->intersect(rays, hits);
  bvh->occluded(rays, blocked);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const Hit& h = hits[i];
    if (h.hit()) {
      require(h.triangle < m.triangle_count(), "hit names a triangle that does not exist");
      require(std::isfinite(h.t) && h.t >= rays[i].tnear && h.t <= rays[i].tfar, "hit t outside [tnear, tfar]");
    } else {
      require(std::isinf(h.t), "a miss with finite t");
    }
    require((blocked[i] != 0) == h.hit(), "occluded and intersect disagree on a ray");
  }
}

void mesh(const std::uint8_t* data, std::size_t size, std::string_view extension) {
  const InputFile file(data, size, extension);
  Mesh m;
  try {
    m = io::read_mesh(file.path());
  } catch (const InputError& e) {
    require(std::string_view(e.what()).rfind(file.path().string() + ":", 0) == 0,
            "the message does not start with the file name: " + std::string(e.what()));
    return;
  }
  check_mesh_invariants(m);
  trace_accepted_mesh(m);
}

void check_cells(const io::CellArray& cells, std::size_t points, const char* what) {
  require(!cells.offsets.empty() && cells.offsets.front() == 0, std::string(what) + ": offsets must start at 0");
  require(std::is_sorted(cells.offsets.begin(), cells.offsets.end()), std::string(what) + ": offsets decrease");
  require(cells.offsets.back() == cells.indices.size(), std::string(what) + ": offsets do not end at the index count");
  for (const std::uint32_t i : cells.indices) require(i < points, std::string(what) + ": cell names a missing point");
}

void check_arrays(const std::vector<io::DataArray>& arrays) {
  for (const io::DataArray& a : arrays) {
    require(a.components >= 1, a.name + ": components < 1");
    const std::size_t values = std::visit([](const auto& v) { return v.size(); }, a.values);
    require(values % std::size_t(a.components) == 0, a.name + ": values are not whole tuples");
  }
}

/// The meshes the qbvh target loads its bytes against: the OFF files its seeds were built from
/// (corpus/qbvh: `quadvis build` on each, the mode byte in front), built here in code with the
/// same floats and triangles, so the seeds load and mutations start from valid trees.
/// 0: a tetrahedron (one leaf); 1: a unit cube (12 triangles, inner nodes); 2: a triangle and a
/// zero-area one (which the tree leaves out).
const std::vector<Mesh>& qbvh_meshes() {
  static const std::vector<Mesh> meshes = [] {
    const auto make = [](std::vector<Vec3f> p, const std::vector<Triangle>& t) {
      Mesh m;
      m.positions = std::move(p);
      for (const Triangle& tri : t) m.add_polygon(tri.data(), 3);
      diagnose(m);
      return m;
    };
    std::vector<Mesh> all;
    all.push_back(make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}}));
    all.push_back(make({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}},
                       {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3}}));
    all.push_back(make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}}, {{0, 1, 2}, {0, 1, 3}}));
    return all;
  }();
  return meshes;
}

}  // namespace

void qbvh(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  const Mesh& m = qbvh_meshes()[data[0] % qbvh_meshes().size()];
  std::vector<unsigned char> bytes(data + 1, data + size);
  if ((data[0] & 0x80) && bytes.size() >= 128) {
    const std::uint64_t payload = bvh::XxHash64::of(bytes.data() + 128, bytes.size() - 128);
    std::memcpy(bytes.data() + 112, &payload, 8);
    const std::uint64_t header = bvh::XxHash64::of(bytes.data(), 120);
    std::memcpy(bytes.data() + 120, &header, 8);
  }
  const InputFile file(bytes.data(), bytes.size(), ".qbvh");
  const auto refused = [&](const InputError& e) {
    require(std::string_view(e.what()).rfind(file.path().string() + ": ", 0) == 0,
            "the message does not start with the file name: " + std::string(e.what()));
  };
  std::optional<QbvhFileInfo> info;
  try {
    info = read_qbvh_info(file.path());
  } catch (const InputError& e) {
    refused(e);
  }
  std::unique_ptr<Qbvh> loaded;
  try {
    loaded = load_qbvh(m, file.path(), Isa::scalar);
  } catch (const InputError& e) {
    refused(e);
    return;
  }
  const auto built = Qbvh::build(m, {}, Isa::scalar);
  static const Vec3f kDirs[] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},  {0, -1, 0}, {0, 0, 1},   {0, 0, -1},
                                {1, 1, 1},  {-1, 1, 1}, {1, -1, 1}, {1, 1, -1}, {-1, -1, -1}, {0.3f, 0.2f, -1}};
  std::vector<Ray> rays;
  for (const Vec3f& o : {Vec3f{0.25f, 0.25f, 0.25f}, Vec3f{0.5f, 0.5f, 3}, Vec3f{-1, 0.3f, 0.2f}})
    for (const Vec3f& d : kDirs) rays.push_back(Ray{.origin = o, .dir = d});
  for (std::uint32_t v = 0; v < m.vertex_count(); ++v)
    for (const Vec3f& d : kDirs) rays.push_back(Ray{.origin = m.positions[v], .dir = d, .skip_vertex = v});
  std::vector<Hit> got(rays.size()), want(rays.size());
  std::vector<std::uint8_t> got_occ(rays.size()), want_occ(rays.size());
  loaded->intersect(rays, got);
  built->intersect(rays, want);
  loaded->occluded(rays, got_occ);
  built->occluded(rays, want_occ);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    require(got_occ[i] == want_occ[i], "a loaded tree answers occluded() unlike the built one");
    require(got[i].triangle == want[i].triangle && std::memcmp(&got[i].t, &want[i].t, sizeof(float)) == 0 &&
                std::memcmp(&got[i].u, &want[i].u, sizeof(float)) == 0 &&
                std::memcmp(&got[i].v, &want[i].v, sizeof(float)) == 0,
            "a loaded tree answers intersect() unlike the built one");
  }
  // Every other kernel path on the same file (avx2 widens the file's nodes to 8-wide ones), and the
  // packets of occluded_from_origin on each: the built tree's answers.
  const auto same_hit = [](const Hit& a, const Hit& b) {
    return a.triangle == b.triangle && std::memcmp(&a.t, &b.t, sizeof(float)) == 0 &&
           std::memcmp(&a.u, &b.u, sizeof(float)) == 0 && std::memcmp(&a.v, &b.v, sizeof(float)) == 0;
  };
  for (const Isa isa : available_isas()) {
    std::unique_ptr<Qbvh> other;
    if (isa != Isa::scalar) other = load_qbvh(m, file.path(), isa);
    const Qbvh* on = other ? other.get() : loaded.get();
    std::vector<std::uint8_t> occ(rays.size()), packets(rays.size());
    on->occluded(rays, occ);
    on->occluded_from_origin(rays, packets);
    on->intersect(rays, got);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      require(occ[i] == want_occ[i] && packets[i] == want_occ[i],
              std::string("a loaded tree on ") + isa_name(isa) + " answers occluded() unlike the built one");
      require(same_hit(got[i], want[i]), std::string("a loaded tree on ") + isa_name(isa) +
                                             " answers intersect() unlike the built one");
    }
  }
  require(info.has_value(), "load_qbvh accepted a file read_qbvh_info refused");
  require(loaded->stats().triangles == built->stats().triangles && loaded->stats().leaves == info->stats.leaves &&
              loaded->stats().inner_nodes == info->stats.inner_nodes,
          "a loaded tree's statistics are not the file's, or it holds other triangles than the built one");
}

void csv(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  const std::size_t columns = std::size_t(data[0] % 8) + 1;
  const InputFile file(data + 1, size - 1, ".csv");
  io::CsvTable t;
  try {
    t = io::read_csv(file.path(), columns);
  } catch (const InputError& e) {
    require(std::string_view(e.what()).rfind(file.path().string() + ":", 0) == 0,
            "the message does not start with the file name: " + std::string(e.what()));
    return;
  }
  require(t.columns == columns && t.rows() > 0, "an accepted table has no rows or the wrong width");
  require(t.values.size() == t.rows() * columns && t.lines.size() == t.rows(), "table arrays disagree in size");
  require(t.header.empty() || t.header.size() == columns + (t.has_id_column ? 1 : 0), "header width");
  for (const double v : t.values) require(std::isfinite(v) && std::isfinite(float(v)), "non-finite value accepted");
  require(std::is_sorted(t.lines.begin(), t.lines.end()), "row lines out of order");
}

void mesh_obj(const std::uint8_t* data, std::size_t size) { mesh(data, size, ".obj"); }
void mesh_off(const std::uint8_t* data, std::size_t size) { mesh(data, size, ".off"); }
void mesh_ply(const std::uint8_t* data, std::size_t size) { mesh(data, size, ".ply"); }
void mesh_stl(const std::uint8_t* data, std::size_t size) { mesh(data, size, ".stl"); }
void mesh_om(const std::uint8_t* data, std::size_t size) { mesh(data, size, ".om"); }

void vtp(const std::uint8_t* data, std::size_t size) {
  const InputFile file(data, size, ".vtp");
  io::PolyData d;
  try {
    d = io::read_vtp(file.path());
  } catch (const InputError& e) {
    require(std::string_view(e.what()).rfind(file.path().string() + ":", 0) == 0,
            "the message does not start with the file name: " + std::string(e.what()));
    return;
  }
  check_cells(d.verts, d.points.size(), "verts");
  check_cells(d.lines, d.points.size(), "lines");
  check_cells(d.polys, d.points.size(), "polys");
  check_arrays(d.point_data);
  check_arrays(d.cell_data);
}

const std::vector<Target>& targets() {
  static const std::vector<Target> all{{"csv", &csv},           {"mesh_obj", &mesh_obj}, {"mesh_off", &mesh_off},
                                       {"mesh_ply", &mesh_ply}, {"mesh_stl", &mesh_stl}, {"mesh_om", &mesh_om},
                                       {"vtp", &vtp},           {"qbvh", &qbvh}};
  return all;
}

int run_or_abort(void (*body)(const std::uint8_t*, std::size_t), const std::uint8_t* data, std::size_t size) {
  try {
    body(data, size);
  } catch (const FuzzFailure& e) {
    std::fprintf(stderr, "fuzz finding: %s\n", e.what());
    std::abort();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz finding: unexpected exception: %s\n", e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "fuzz finding: unexpected exception of unknown type\n");
    std::abort();
  }
  return 0;
}

}  // namespace quadvis::fuzz
