/// \file compare_tracers and accumulate of check.hpp: two tracers on identical rays, answer by
/// answer, every disagreement classified by classify.cpp. Used by `quadvis check`
/// (tools/quadvis/cmd_check.cpp) and the check tests.

#include <quadvis/check.hpp>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

namespace quadvis::check {
namespace {

/// The difference of two closest hits' t, relative to the scale the float computation works
/// at: D = the larger of |t|·|dir| and the distance from the ray's origin to the farthest
/// vertex of either triangle. The watertight test computes t from the vertices minus the
/// origin, so its rounding is a few u·D (over the cosine to the plane), not a few u·t: a hit
/// close to the origin on a large triangle has a t accurate to u·D, which |Δt|/t would call
/// a large error. For a triangle small next to its distance, D ≈ t·|dir| and this is |Δt|/t.
double t_difference(const Mesh& mesh, const Ray& ray, const Hit& a, const Hit& b) {
  const Vec3d o = to_double(ray.origin);
  const double len = length(to_double(ray.dir));
  double scale = std::max(std::fabs(double(a.t)), std::fabs(double(b.t))) * len;
  for (const std::uint32_t id : {a.triangle, b.triangle})
    for (const std::uint32_t v : mesh.triangles[id]) scale = std::max(scale, length(to_double(mesh.positions[v]) - o));
  return scale > 0 ? std::fabs(double(a.t) - double(b.t)) * len / scale : 0.0;
}

/// Worst first (check.hpp, Agreement::worst): genuine, then farther from an edge, then larger
/// t error, then lower ray index (a total order, so the list is the same for any thread count).
bool worse(const Disagreement& a, const Disagreement& b) {
  if (a.classification != b.classification) return a.classification == Classification::genuine;
  if (a.distance_to_edge_relative != b.distance_to_edge_relative)
    return a.distance_to_edge_relative > b.distance_to_edge_relative;
  if (a.t_relative_error != b.t_relative_error) return a.t_relative_error > b.t_relative_error;
  return a.ray < b.ray;
}

void keep_worst(std::vector<Disagreement>& list, std::size_t max_worst) {
  std::sort(list.begin(), list.end(), worse);
  if (list.size() > max_worst) list.resize(max_worst);
}

/// True when `ray` meets triangle `id` at |cos(normal, dir)| ≥ kSteepCosine.
bool steep(const Mesh& mesh, const Ray& ray, std::uint32_t id) {
  const Triangle& t = mesh.triangles[id];
  const Vec3d a = to_double(mesh.positions[t[0]]);
  const Vec3d n = cross(to_double(mesh.positions[t[1]]) - a, to_double(mesh.positions[t[2]]) - a);
  const Vec3d d = to_double(ray.dir);
  const double scale = length(n) * length(d);
  return scale > 0 && std::fabs(dot(n, d)) >= kSteepCosine * scale;
}

/// Runs body(begin, end) over [0, n) in parallel chunks; returns the wall-clock seconds.
template <class Body>
double timed_pass(std::size_t n, std::size_t chunk, const Body& body) {
  const auto start = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, std::max<std::size_t>(chunk, 1)),
                    [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// The closest hits name different triangles X (nearer, at t_x) and Y (at t_y > t_x) beyond a
/// tie. Two ways rounding explains it: X is grazed (the exact ray misses it, or meets it
/// later), or the order of X and Y flipped because the fast tracer's t on X is off by at least
/// t_y − t_x. The oracle's t are exact to double rounding, and the tracer naming Y compared
/// its t on X against the very t_y it reports, so only X's error counts: the watertight t is
/// off by up to the tolerance across X's plane, so the flip needs (t_y − t_x)·|dir|·cos_x ≤ tol
/// — the t_proximity of X at t_x and t_y (Feature::oblique).
Proximity contested_nearer(const Mesh& mesh, const Ray& ray, const Hit& nearer, const Hit& farther) {
  Proximity p = proximity(mesh, ray, nearer.triangle, nearer.t);
  const Proximity order = t_proximity(mesh, ray, nearer.triangle, nearer.t, farther.t);
  if (order.relative() < p.relative()) p = order;
  return p;
}

}  // namespace

Agreement compare_tracers(const Tracer& fast, const Tracer& oracle, const Mesh& mesh, std::span<const Ray> rays,
                          const CompareOptions& opt) {
  const std::size_t n = rays.size();
  std::vector<std::uint8_t> fast_occ(n), oracle_occ(n);
  std::vector<Hit> fast_hit(n), oracle_hit(n);
  Agreement a;
  a.rays = n;

  // Each tracer's passes run alone, so their wall-clock times compare like for like.
  std::atomic<std::uint64_t> done{0};
  const std::uint64_t total = 4 * std::uint64_t(n);
  auto report = [&](std::size_t count) {
    const std::uint64_t now = done.fetch_add(count) + count;
    if (opt.progress) opt.progress(now, total);
  };
  auto occluded_pass = [&](const Tracer& tracer, std::vector<std::uint8_t>& out) {
    return timed_pass(n, opt.chunk, [&](std::size_t b, std::size_t e) {
      tracer.occluded(rays.subspan(b, e - b), std::span<std::uint8_t>(out).subspan(b, e - b));
      report(e - b);
    });
  };
  auto intersect_pass = [&](const Tracer& tracer, std::vector<Hit>& out) {
    return timed_pass(n, opt.chunk, [&](std::size_t b, std::size_t e) {
      tracer.intersect(rays.subspan(b, e - b), std::span<Hit>(out).subspan(b, e - b));
      report(e - b);
    });
  };
  a.fast_occluded_seconds = occluded_pass(fast, fast_occ);
  a.fast_intersect_seconds = intersect_pass(fast, fast_hit);
  a.oracle_occluded_seconds = occluded_pass(oracle, oracle_occ);
  a.oracle_intersect_seconds = intersect_pass(oracle, oracle_hit);

  // The comparison itself is a few operations a ray, and the rare disagreement a few dozen
  // more: sequential, so counts and order need no merging.
  std::vector<Disagreement> found;
  for (std::size_t i = 0; i < n; ++i) {
    const bool occlusion_ok = (fast_occ[i] != 0) == (oracle_occ[i] != 0);
    const Hit& f = fast_hit[i];
    const Hit& o = oracle_hit[i];
    bool closest_ok = false, t_ok = false;
    double t_error = 0.0;
    if (!f.hit() && !o.hit()) {
      closest_ok = t_ok = true;
    } else if (f.hit() && o.hit()) {
      t_error = t_difference(mesh, rays[i], f, o);
      t_ok = t_error <= opt.t_relative_tolerance;
      if (f.triangle == o.triangle) {
        closest_ok = true;
      } else if (t_error <= opt.tie_relative_tolerance) {
        // Both triangles are met at the same point (a shared edge or vertex, or coincident
        // faces): the watertight rule names the lowest id, the oracle whichever it finds.
        closest_ok = true;
        ++a.ties;
      }
      if (closest_ok) {
        a.max_t_rel_error = std::max(a.max_t_rel_error, t_error);
        if (t_error > a.max_t_rel_error_steep && steep(mesh, rays[i], o.triangle))
          a.max_t_rel_error_steep = t_error;
      }
    }
    a.occlusion_agree += occlusion_ok;
    a.closest_agree += closest_ok;
    a.t_agree += t_ok;
    if (occlusion_ok && closest_ok && t_ok) continue;

    Disagreement d;
    d.ray = i;
    d.query = rays[i];
    d.fast_occluded = fast_occ[i] != 0;
    d.oracle_occluded = oracle_occ[i] != 0;
    d.fast_hit = f;
    d.oracle_hit = o;
    d.t_relative_error = t_error;
    const Ray& ray = rays[i];
    if (!occlusion_ok) {
      d.kind = DisagreementKind::occlusion;
      // The tracer that says occluded met a triangle the other did not: its closest hit is
      // one (the only one, unless the other tracer is wrong on an interior). Without a
      // closest hit the triangle is unknown, and the disagreement stays genuine.
      const Hit& h = d.fast_occluded ? f : o;
      if (h.hit()) d.contested = proximity(mesh, ray, h.triangle, h.t);
    } else if (!closest_ok) {
      d.kind = DisagreementKind::closest_triangle;
      if (f.hit() && o.hit()) {
        // The nearer hit is the triangle one tracer saw and the other did not see first.
        d.contested = f.t <= o.t ? contested_nearer(mesh, ray, f, o) : contested_nearer(mesh, ray, o, f);
      } else {
        const Hit& h = f.hit() ? f : o;
        d.contested = proximity(mesh, ray, h.triangle, h.t);
      }
    } else {
      // Same triangle (a tie is within 1e-6, hence within t tolerance): only t differs.
      d.kind = DisagreementKind::t;
      d.contested = t_proximity(mesh, ray, o.triangle, f.t, o.t);
    }
    d.distance_to_edge_relative = d.contested.relative();
    d.classification = classify(d.contested, opt.grazing_ulps);
    if (d.classification == Classification::grazing)
      ++a.grazing;
    else
      ++a.genuine;
    found.push_back(d);
  }
  keep_worst(found, opt.max_worst);
  a.worst = std::move(found);
  return a;
}

void accumulate(Agreement& total, const Agreement& part, std::size_t ray_offset, std::size_t max_worst) {
  total.rays += part.rays;
  total.occlusion_agree += part.occlusion_agree;
  total.closest_agree += part.closest_agree;
  total.ties += part.ties;
  total.t_agree += part.t_agree;
  total.grazing += part.grazing;
  total.genuine += part.genuine;
  total.max_t_rel_error = std::max(total.max_t_rel_error, part.max_t_rel_error);
  total.max_t_rel_error_steep = std::max(total.max_t_rel_error_steep, part.max_t_rel_error_steep);
  total.fast_occluded_seconds += part.fast_occluded_seconds;
  total.fast_intersect_seconds += part.fast_intersect_seconds;
  total.oracle_occluded_seconds += part.oracle_occluded_seconds;
  total.oracle_intersect_seconds += part.oracle_intersect_seconds;
  for (Disagreement d : part.worst) {
    d.ray += ray_offset;
    total.worst.push_back(d);
  }
  keep_worst(total.worst, max_worst);
}

}  // namespace quadvis::check
