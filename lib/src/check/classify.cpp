/// \file The disagreement classifier of check.hpp: how near a ray passes to what decides
/// whether it hits a triangle (its outline, its window's ends, its plane for t), measured in
/// double from the float inputs, against a tolerance of k float ulps of the magnitudes
/// involved (derivation at kGrazingUlps in check.hpp). Used by compare_tracers (compare.cpp).
///
/// Plain double geometry, no CGAL: the measure must not depend on the oracle it judges.

#include <quadvis/check.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace quadvis::check {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double max_abs(Vec3d a) { return std::max({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)}); }

/// Distance from p to the segment [a, b] in 3-D.
double point_segment_distance(Vec3d p, Vec3d a, Vec3d b) {
  const Vec3d e = b - a;
  const double ee = dot(e, e);
  const double s = ee > 0 ? std::clamp(dot(p - a, e) / ee, 0.0, 1.0) : 0.0;
  return length(p - (a + e * s));
}

/// Distance from p to the (filled) triangle abc; for a zero-area one, to its edges.
double point_triangle_distance(Vec3d p, Vec3d a, Vec3d b, Vec3d c) {
  const Vec3d n = cross(b - a, c - a);
  const double nn = dot(n, n);
  if (nn > 0) {
    // Inside the prism over the triangle when p lies on the inner side of all three edges
    // (seen along n): then the distance is the one to the plane.
    const bool inside = dot(cross(b - a, p - a), n) >= 0 && dot(cross(c - b, p - b), n) >= 0 &&
                        dot(cross(a - c, p - c), n) >= 0;
    if (inside) return std::fabs(dot(p - a, n)) / std::sqrt(nn);
  }
  return std::min({point_segment_distance(p, a, b), point_segment_distance(p, b, c), point_segment_distance(p, c, a)});
}

/// Two unit vectors completing unit d to an orthonormal basis: the plane the ray is seen in
/// end-on. Crossing with the axis least aligned with d keeps the cross product well away from 0.
void plane_basis(Vec3d d, Vec3d& e1, Vec3d& e2) {
  const double ax = std::fabs(d.x), ay = std::fabs(d.y), az = std::fabs(d.z);
  const Vec3d axis = (ax <= ay && ax <= az) ? Vec3d{1, 0, 0} : (ay <= az ? Vec3d{0, 1, 0} : Vec3d{0, 0, 1});
  e1 = cross(d, axis);
  e1 = e1 * (1.0 / length(e1));
  e2 = cross(d, e1);
}

struct TriangleGeometry {
  Vec3d v[3];
};

TriangleGeometry geometry_of(const Mesh& mesh, std::uint32_t triangle) {
  const Triangle& t = mesh.triangles[triangle];
  return {{to_double(mesh.positions[t[0]]), to_double(mesh.positions[t[1]]), to_double(mesh.positions[t[2]])}};
}

/// M of check.hpp: the largest coordinate of the vertices and origin, plus that of t·dir.
double magnitude_of(const TriangleGeometry& g, Vec3d o, Vec3d d, double t) {
  const double m = std::max({max_abs(g.v[0]), max_abs(g.v[1]), max_abs(g.v[2]), max_abs(o)});
  return m + (std::isfinite(t) ? max_abs(d * t) : 0.0);
}

}  // namespace

const char* kind_name(DisagreementKind kind) {
  switch (kind) {
    case DisagreementKind::occlusion: return "occlusion";
    case DisagreementKind::closest_triangle: return "closest_triangle";
    case DisagreementKind::t: return "t";
  }
  return "?";
}

const char* classification_name(Classification c) { return c == Classification::grazing ? "grazing" : "genuine"; }

const char* feature_name(Feature feature) {
  switch (feature) {
    case Feature::none: return "none";
    case Feature::vertex: return "vertex";
    case Feature::edge: return "edge";
    case Feature::window_end: return "window_end";
    case Feature::oblique: return "oblique";
  }
  return "?";
}

Proximity proximity(const Mesh& mesh, const Ray& ray, std::uint32_t triangle, double t_hit) {
  const TriangleGeometry g = geometry_of(mesh, triangle);
  const Vec3d o = to_double(ray.origin);
  const Vec3d d = to_double(ray.dir);
  const double tnear = ray.tnear, tfar = ray.tfar;
  Proximity p;
  p.triangle = triangle;
  const double dd = dot(d, d);
  double t_nearest = kInf;  // where along the ray the outline comes nearest

  if (dd > 0 && std::isfinite(dd)) {
    // The ray end-on: vertex i becomes the 2-D point q[i] (offset from the ray's line) at
    // parameter s[i] along the ray. The nearest point of each edge's image to the origin of
    // the plane is the nearest approach of the ray's line to that edge.
    const double len = std::sqrt(dd);
    Vec3d e1, e2;
    plane_basis(d * (1.0 / len), e1, e2);
    double qx[3], qy[3], s[3];
    for (int i = 0; i < 3; ++i) {
      const Vec3d w = g.v[i] - o;
      qx[i] = dot(w, e1);
      qy[i] = dot(w, e2);
      s[i] = dot(w, d) / dd;
    }
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3;
      const double ex = qx[j] - qx[i], ey = qy[j] - qy[i];
      const double ee = ex * ex + ey * ey;
      // lambda: position of the nearest point along the edge's image (0 at vertex i).
      const double lambda = ee > 0 ? std::clamp(-(qx[i] * ex + qy[i] * ey) / ee, 0.0, 1.0) : 0.0;
      const double cx = qx[i] + ex * lambda, cy = qy[i] + ey * lambda;
      const double dist = std::sqrt(cx * cx + cy * cy);
      // An edge parallel to the ray is one point end-on, met over the range [s_i, s_j]:
      // the window test then asks for any overlap.
      const double s_lo = ee > 0 ? s[i] + (s[j] - s[i]) * lambda : std::min(s[i], s[j]);
      const double s_hi = ee > 0 ? s_lo : std::max(s[i], s[j]);
      if (dist < p.edge_distance) {
        p.edge_distance = dist;
        t_nearest = std::clamp(0.5 * (s_lo + s_hi), tnear, tfar);
      }
      // Counted only where the closest approach lies in the window, give or take the
      // distance itself in units of t: just outside, the window's end point is then within
      // about √2 times that distance of the edge, as close as the line itself.
      const double slack = dist / len;
      const bool in_window = s_hi >= tnear - slack && s_lo <= tfar + slack;
      if (in_window && dist < p.distance) {
        p.distance = dist;
        p.nearest = (ee > 0 && lambda > 0.0 && lambda < 1.0) ? Feature::edge : Feature::vertex;
      }
    }
  }

  // The window's ends: hit or miss also hangs on a t that lands within rounding of tnear or tfar.
  const double ends[2] = {tnear, tfar};
  for (const double t_end : ends) {
    if (!std::isfinite(t_end)) continue;
    const double dist = point_triangle_distance(o + d * t_end, g.v[0], g.v[1], g.v[2]);
    if (dist < p.distance) {
      p.distance = dist;
      p.nearest = Feature::window_end;
    }
  }

  p.magnitude = magnitude_of(g, o, d, std::isfinite(t_hit) ? t_hit : t_nearest);
  return p;
}

Proximity t_proximity(const Mesh& mesh, const Ray& ray, std::uint32_t triangle, double t_a, double t_b) {
  Proximity p = proximity(mesh, ray, triangle, std::max(std::fabs(t_a), std::fabs(t_b)));
  const TriangleGeometry g = geometry_of(mesh, triangle);
  const Vec3d n = cross(g.v[1] - g.v[0], g.v[2] - g.v[0]);
  const double nn = dot(n, n);
  // A zero-area triangle has no plane to measure across: leave the distance infinite (genuine).
  p.distance = nn > 0 ? std::fabs(t_a - t_b) * std::fabs(dot(n, to_double(ray.dir))) / std::sqrt(nn) : kInf;
  p.nearest = Feature::oblique;
  return p;
}

Classification classify(const Proximity& p, double grazing_ulps) {
  if (p.triangle == kInvalid) return Classification::genuine;
  return p.ulps() <= grazing_ulps ? Classification::grazing : Classification::genuine;
}

}  // namespace quadvis::check
