#include <quadvis/ao.hpp>
#include <quadvis/error.hpp>

#include "geometry/sampling.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>

namespace quadvis {

std::vector<Vec3f> triangle_normals(const Mesh& mesh) {
  std::vector<Vec3f> n(mesh.triangles.size());
  for (std::size_t t = 0; t < n.size(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    const Vec3d a = to_double(mesh.positions[tri[0]]);
    const Vec3d c = cross(to_double(mesh.positions[tri[1]]) - a, to_double(mesh.positions[tri[2]]) - a);
    const double l = length(c);
    n[t] = l > 0 ? Vec3f{float(c.x / l), float(c.y / l), float(c.z / l)} : Vec3f{};
  }
  return n;
}

std::vector<Vec3f> vertex_normals(const Mesh& mesh, NormalSource source) {
  if (source == NormalSource::automatic) source = mesh.normals.empty() ? NormalSource::area : NormalSource::file;
  if (source == NormalSource::file) {
    if (mesh.normals.size() != mesh.positions.size())
      throw InputError("--normals file: the mesh file has no vertex normals (use --normals area or angle)");
    std::vector<Vec3f> n(mesh.normals.size());
    for (std::size_t i = 0; i < n.size(); ++i) n[i] = normalize(mesh.normals[i]);
    return n;
  }
  // Accumulate in double so the result does not depend on rounding order beyond the sum.
  std::vector<Vec3d> acc(mesh.positions.size());
  for (const Triangle& tri : mesh.triangles) {
    const Vec3d p[3] = {to_double(mesh.positions[tri[0]]), to_double(mesh.positions[tri[1]]),
                        to_double(mesh.positions[tri[2]])};
    const Vec3d c = cross(p[1] - p[0], p[2] - p[0]);  // length = 2·area
    const double l = length(c);
    if (l == 0) continue;
    for (int k = 0; k < 3; ++k) {
      double w = 1.0;  // area weighting: the unnormalised cross product carries the area
      if (source == NormalSource::angle) {
        const Vec3d e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
        const double denom = length(e1) * length(e2);
        w = denom > 0 ? std::acos(std::clamp(dot(e1, e2) / denom, -1.0, 1.0)) / l : 0.0;
      }
      acc[tri[k]] = acc[tri[k]] + c * w;
    }
  }
  std::vector<Vec3f> n(acc.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    const double l = length(acc[i]);
    n[i] = l > 0 ? Vec3f{float(acc[i].x / l), float(acc[i].y / l), float(acc[i].z / l)} : Vec3f{};
  }
  return n;
}

Vec3f ao_direction(Vec3f normal, unsigned i, unsigned n, std::uint64_t seed, std::uint64_t point) {
  // Hammersley point i of n, shifted modulo 1 by a per-point offset (Cranley–Patterson
  // rotation): each point gets its own well-stratified set, so neighbouring vertices'
  // errors are uncorrelated instead of forming a visible pattern.
  const std::uint64_t h = geometry::mix64(seed ^ geometry::mix64(point));
  float u1 = (float(i) + 0.5f) / float(n) + geometry::unit_float(h);
  float u2 = geometry::radical_inverse2(i) + geometry::unit_float(geometry::mix64(h));
  u1 -= std::floor(u1);
  u2 -= std::floor(u2);
  // Malley's method: uniform on the disc, projected up to the hemisphere = cosine-weighted.
  const float r = std::sqrt(u1), phi = 6.28318530717958647692f * u2;
  const float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.0f, 1.0f - u1));
  Vec3f t, b;
  geometry::orthonormal_basis(normal, t, b);
  return normalize(t * x + b * y + normal * z);
}

AoRayGenerator::AoRayGenerator(const Mesh& mesh, const AoOptions& opt) : options_(opt) {
  if (opt.samples == 0) throw InputError("--samples must be at least 1");
  // Hammersley's first coordinate (i + 1/2)/n is computed in float: beyond 2^24 samples
  // neighbouring directions would coincide.
  if (opt.samples > (1u << 24)) throw InputError("--samples must be at most 16777216");
  if (!(opt.max_distance > 0)) throw InputError("--max-distance must be positive");
  if (!opt.per_face) {
    normals_ = vertex_normals(mesh, opt.normals);
    sources_.resize(mesh.positions.size());
    for (std::uint32_t v = 0; v < sources_.size(); ++v) sources_[v] = {mesh.positions[v], normals_[v], v, kInvalid};
    return;
  }
  const std::vector<Vec3f> tn = triangle_normals(mesh);
  const std::size_t polygons = mesh.polygon_count();
  sources_.resize(polygons);
  normals_.assign(polygons, Vec3f{});
  // The polygon's largest triangle represents it.
  std::vector<double> best_area(polygons, 0.0);
  for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    const Vec3d a = to_double(mesh.positions[tri[0]]), b = to_double(mesh.positions[tri[1]]),
                c = to_double(mesh.positions[tri[2]]);
    const double area = length(cross(b - a, c - a));
    const std::uint32_t p = mesh.triangle_polygon[t];
    if (area <= best_area[p]) continue;
    best_area[p] = area;
    const Vec3d centroid = (a + b + c) * (1.0 / 3.0);
    sources_[p] = {{float(centroid.x), float(centroid.y), float(centroid.z)}, tn[t], kInvalid, t};
    normals_[p] = tn[t];
  }
}

Ray AoRayGenerator::ray(std::size_t point, unsigned sample) const {
  const Source& s = sources_[point];
  Ray r;
  r.origin = s.origin;
  r.dir = ao_direction(s.normal, sample, options_.samples, options_.seed, point);
  r.tnear = 0.0f;
  r.tfar = options_.max_distance;
  r.skip_vertex = s.skip_vertex;
  r.skip_triangle = s.skip_triangle;
  return r;
}

void AoRayGenerator::rays(std::size_t point, std::span<Ray> out) const {
  for (unsigned i = 0; i < out.size(); ++i) out[i] = ray(point, i);
}

AoResult ambient_occlusion(const Tracer& tracer, const Mesh& mesh, const AoOptions& opt) {
  const AoRayGenerator gen(mesh, opt);
  return ambient_occlusion(tracer, gen, 0, gen.points());
}

AoResult ambient_occlusion(const Tracer& tracer, const AoRayGenerator& gen, std::size_t first, std::size_t count) {
  const AoOptions& opt = gen.options();
  AoResult result;
  result.normals.assign(gen.normals().begin() + std::ptrdiff_t(first), gen.normals().begin() + std::ptrdiff_t(first + count));
  result.ao.assign(count, 1.0f);
  if (opt.bent_normals) result.bent_normals = result.normals;
  std::uint64_t casting = 0;
  for (std::size_t p = first; p < first + count; ++p) casting += gen.casts_rays(p);
  const std::uint64_t total = casting * opt.samples;
  std::atomic<std::uint64_t> done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(first, first + count, 64), [&](const tbb::blocked_range<std::size_t>& range) {
    std::vector<Ray> rays(opt.samples);
    std::vector<std::uint8_t> occluded(opt.samples);
    for (std::size_t p = range.begin(); p < range.end(); ++p) {
      if (!gen.casts_rays(p)) continue;
      gen.rays(p, rays);
      tracer.occluded_from_origin(rays, occluded);
      unsigned open = 0;
      Vec3d bent{};
      for (unsigned i = 0; i < opt.samples; ++i) {
        if (occluded[i]) continue;
        ++open;
        bent = bent + to_double(rays[i].dir);
      }
      // Cosine-weighted directions: the estimator of (1/pi) * integral of V cos is the open fraction.
      result.ao[p - first] = float(double(open) / double(opt.samples));
      if (opt.bent_normals) {
        const double l = length(bent);
        if (l > 0) result.bent_normals[p - first] = {float(bent.x / l), float(bent.y / l), float(bent.z / l)};
      }
    }
    std::uint64_t chunk = 0;
    for (std::size_t p = range.begin(); p < range.end(); ++p) chunk += gen.casts_rays(p) ? opt.samples : 0;
    const std::uint64_t now = done.fetch_add(chunk) + chunk;
    if (opt.progress) opt.progress(now, total);
  });
  result.rays = total;
  return result;
}

}  // namespace quadvis
