/// \file The oracle tracer: CGAL's AABB_tree over our own triangles, Epick kernel.
///
/// What is exact and what is not (CGAL 5.5, Epick = exact predicates, inexact constructions):
/// - The coordinates: every float position converts to double exactly, so this tree and our
///   own BVHs see bit-identical triangles.
/// - The query: [tnear, tfar] becomes CGAL points origin + tnear·dir and origin + tfar·dir,
///   computed in double, which rounds unless tnear (tfar) is 0 or the sum happens to be
///   representable. CGAL stores a Ray_3 as two points, source and source + dir, so that second
///   point is a rounded sum as well (exact when origin and dir are floats whose exponents
///   differ by less than 29: a float has 24 significant bits, a double 53).
///   The predicates below are exact for the query as built, not for the ideal real ray.
/// - `occluded`: exact (do_intersect, and a traversal of our own with the same exact
///   predicates when a skip rule is set).
/// - `intersect`: first_intersection with the skip rule; its hit point is constructed in
///   double, so t, u, v are accurate to a few ulps of double — compare t with a tolerance.
///   Where it finds nothing but the exact predicates do (grazing hits, see intersect_one),
///   the exact answer wins: intersect hits exactly when occluded does.
///
/// CGAL types appear in this file only (DESIGN.md, "Layout").

#include <quadvis/check.hpp>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <type_traits>
#include <variant>
#include <vector>

namespace quadvis::check {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point3 = Kernel::Point_3;
using Vector3 = Kernel::Vector_3;
using Ray3 = Kernel::Ray_3;
using Segment3 = Kernel::Segment_3;
using Triangle3 = Kernel::Triangle_3;

/// One of our triangles as a CGAL AABB primitive (the AABBPrimitive concept): its id is our
/// triangle index, so hits name our triangles; its datum lives in the tracer's own array,
/// which keeps the primitive at 16 bytes (the build sorts primitives, so small ones pay).
class TrianglePrimitive {
public:
  using Id = std::uint32_t;
  using Datum = Triangle3;
  using Datum_reference = const Triangle3&;
  using Point = Point3;

  /// CGAL's AABB_tree::insert(first, beyond, extra) constructs each primitive from an
  /// iterator and the extra arguments: here an iterator over triangle ids and the base of
  /// the datum array.
  TrianglePrimitive(std::vector<Id>::const_iterator id, const Triangle3* triangles)
      : triangle_(triangles + *id), id_(*id) {}

  Datum_reference datum() const { return *triangle_; }
  Id id() const { return id_; }
  /// CGAL splits nodes at the median of reference points; the centroid splits long thin
  /// triangles better than a vertex does (CGAL's own triangle primitive uses vertex 0).
  Point reference_point() const {
    return Kernel::Construct_centroid_3()(triangle_->vertex(0), triangle_->vertex(1), triangle_->vertex(2));
  }

private:
  const Triangle3* triangle_;
  Id id_;
};

using Traits = CGAL::AABB_traits<Kernel, TrianglePrimitive>;
using Tree = CGAL::AABB_tree<Traits>;

/// The self-intersection rule of ray.hpp as CGAL's skip functor: true means "never hit".
class SkipRule {
public:
  SkipRule(const Mesh& mesh, const Ray& ray) : mesh_(&mesh), ray_(ray) {}

  bool active() const { return ray_.skip_vertex != kInvalid || ray_.skip_triangle != kInvalid; }
  bool operator()(std::uint32_t id) const { return skips(*mesh_, ray_, id); }

private:
  const Mesh* mesh_;  // a pointer, not a reference: CGAL copies the functor
  Ray ray_;
};

/// Traversal traits (the concept AABB_tree::traversal drives: go_further, intersection,
/// do_intersect) that stop at the first primitive the skip rule lets through and the query
/// meets. AABB_tree::do_intersect cannot skip; this is the same traversal with the same exact
/// predicates plus the rule, so skipping costs no exactness.
template <class Query>
class FirstUnskippedPrimitive {
public:
  FirstUnskippedPrimitive(const Traits& traits, const SkipRule& skip) : traits_(traits), skip_(skip) {}

  bool go_further() const { return found_ == kInvalid; }
  void intersection(const Query& query, const TrianglePrimitive& primitive) {
    if (!skip_(primitive.id()) && traits_.do_intersect_object()(query, primitive)) found_ = primitive.id();
  }
  template <class Node>
  bool do_intersect(const Query& query, const Node& node) const {
    return traits_.do_intersect_object()(query, node.bbox());
  }
  /// The primitive found, or kInvalid.
  std::uint32_t found() const { return found_; }

private:
  const Traits& traits_;
  const SkipRule& skip_;
  std::uint32_t found_ = kInvalid;
};

/// Traversal traits that list every primitive the skip rule lets through and the query
/// meets (exact predicates, no early exit).
template <class Query>
class UnskippedPrimitives {
public:
  UnskippedPrimitives(const Traits& traits, const SkipRule& skip) : traits_(traits), skip_(skip) {}

  bool go_further() const { return true; }
  void intersection(const Query& query, const TrianglePrimitive& primitive) {
    if (!skip_(primitive.id()) && traits_.do_intersect_object()(query, primitive)) found_.push_back(primitive.id());
  }
  template <class Node>
  bool do_intersect(const Query& query, const Node& node) const {
    return traits_.do_intersect_object()(query, node.bbox());
  }
  const std::vector<std::uint32_t>& found() const { return found_; }

private:
  const Traits& traits_;
  const SkipRule& skip_;
  std::vector<std::uint32_t> found_;
};

/// The window origin + t·dir, t in [tnear, tfar], as the CGAL object that covers it:
/// a Ray3 when tfar is +inf, a Segment3 when finite, a Point3 when the window is one point
/// (dir = 0, tnear = tfar, or both ends rounding to the same point — CGAL's segment
/// predicates assume a non-degenerate segment). Nothing when no t can qualify: NaN or
/// infinity in the ray (tfar = +inf excepted), or tnear > tfar.
using Query = std::variant<Point3, Ray3, Segment3>;

std::optional<Query> make_query(const Ray& ray) {
  if (!is_finite(ray.origin) || !is_finite(ray.dir) || !std::isfinite(ray.tnear) || std::isnan(ray.tfar))
    return std::nullopt;
  if (!(ray.tnear <= ray.tfar)) return std::nullopt;
  const Vec3d o = to_double(ray.origin);
  const Vec3d d = to_double(ray.dir);
  // Each tnear·dir component is exact (float × float fits in a double); the sum rounds.
  const Vec3d start = o + d * static_cast<double>(ray.tnear);
  const Point3 source(start.x, start.y, start.z);
  if (d.x == 0.0 && d.y == 0.0 && d.z == 0.0) return Query(source);
  if (std::isinf(ray.tfar)) return Query(Ray3(source, Vector3(d.x, d.y, d.z)));
  const Vec3d end = o + d * static_cast<double>(ray.tfar);
  const Point3 target(end.x, end.y, end.z);
  if (source == target) return Query(source);
  return Query(Segment3(source, target));
}

/// A position as a CGAL point: float → double is exact.
Point3 to_point(Vec3f p) { return Point3(p.x, p.y, p.z); }

/// Zero-area triangles are kept out of the tree: CGAL's triangle predicates have undefined
/// behaviour on them. The project's definition (mesh.hpp: cross product exactly zero in
/// double) is tested, and so is exact collinearity, which is what CGAL actually needs and can
/// differ when the double cross product rounds; a triangle is dropped when either holds.
bool is_zero_area(const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const Vec3d n = cross(to_double(b) - to_double(a), to_double(c) - to_double(a));
  if (n.x == 0.0 && n.y == 0.0 && n.z == 0.0) return true;
  return CGAL::collinear(to_point(a), to_point(b), to_point(c));
}

class CgalTracer final : public Tracer {
public:
  explicit CgalTracer(const Mesh& mesh) : mesh_(mesh) {
    triangles_.reserve(mesh.triangles.size());
    std::vector<std::uint32_t> kept;
    kept.reserve(mesh.triangles.size());
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const Triangle& tri = mesh.triangles[t];
      const Vec3f& a = mesh.positions[tri[0]];
      const Vec3f& b = mesh.positions[tri[1]];
      const Vec3f& c = mesh.positions[tri[2]];
      triangles_.emplace_back(to_point(a), to_point(b), to_point(c));
      if (!is_zero_area(a, b, c)) kept.push_back(static_cast<std::uint32_t>(t));
    }
    tree_.insert(kept.cbegin(), kept.cend(), triangles_.data());
    if (kept.size() == 1) single_id_ = kept.front();
    // The tree builds lazily on the first query, under a mutex; building here keeps queries
    // read-only, hence safe to run concurrently. No accelerate_distance_queries(): its k-d
    // tree serves only distance queries, which this tracer never asks.
    tree_.build();
  }

  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> out) const override {
    if (out.size() != rays.size()) throw std::invalid_argument("cgal tracer: occluded: out.size() != rays.size()");
    for (std::size_t i = 0; i < rays.size(); ++i) out[i] = occluded_one(rays[i]) ? 1 : 0;
  }

  void intersect(std::span<const Ray> rays, std::span<Hit> out) const override {
    if (out.size() != rays.size()) throw std::invalid_argument("cgal tracer: intersect: out.size() != rays.size()");
    for (std::size_t i = 0; i < rays.size(); ++i) out[i] = intersect_one(rays[i]);
  }

  std::string name() const override { return "cgal"; }

private:
  /// The first unskipped triangle the query meets (exact), or kInvalid. AABB_tree::traversal
  /// is public but documented as internal in CGAL 5.5; it is the only way to run the tree's
  /// exact do_intersect traversal with a filter and an early exit.
  template <class Q>
  std::uint32_t first_unskipped(const Q& query, const SkipRule& skip) const {
    FirstUnskippedPrimitive<Q> traits(tree_.traits(), skip);
    tree_.traversal(query, traits);
    return traits.found();
  }

  bool occluded_one(const Ray& ray) const {
    const std::optional<Query> query = make_query(ray);
    if (!query || tree_.empty()) return false;
    const SkipRule skip(mesh_, ray);
    return std::visit(
        [&](const auto& q) {
          return skip.active() ? first_unskipped(q, skip) != kInvalid : tree_.do_intersect(q);
        },
        *query);
  }

  Hit intersect_one(const Ray& ray) const {
    const std::optional<Query> query = make_query(ray);
    if (!query || tree_.empty()) return Hit{};
    const SkipRule skip(mesh_, ray);
    if (const Point3* point = std::get_if<Point3>(&*query)) {
      // A one-point window: every qualifying t names this point, and the closest is tnear.
      const std::uint32_t id = first_unskipped(*point, skip);
      if (id == kInvalid) return Hit{};
      return make_hit(ray, Candidate{id, *point, static_cast<double>(ray.tnear)});
    }
    // first_intersection takes a Ray_3 only: a finite window is traced as the ray from
    // tnear and cut at tfar, which is right because the ray's first hit is the window's.
    // That ray runs through the segment's own two points, not source + dir (which would
    // round differently): it is then exactly the line `occluded` tests.
    const Ray3 ray3 = std::holds_alternative<Ray3>(*query)
                          ? std::get<Ray3>(*query)
                          : Ray3(std::get<Segment3>(*query).source(), std::get<Segment3>(*query).target());
    std::optional<Candidate> best;
    // CGAL 5.5's first_intersection tests a one-primitive tree directly, without asking skip.
    if (single_id_ == kInvalid || !skip(single_id_)) {
      if (const auto found = tree_.first_intersection(ray3, skip))
        best = candidate(ray, ray3, found->second, found->first);
    }
    if (!best || best->t > static_cast<double>(ray.tfar)) {
      // first_intersection can lose a hit that grazes an edge, which the exact predicates
      // of `occluded` still see: its Ray_3 ∩ Triangle_3 relies on a constructed point (see
      // construct_hit) and it prunes boxes by distances in plain double. On armadillo,
      // segments running along a mesh edge did this, about 1 in 10,000 vertex-to-vertex
      // segments. Asking the exact predicates, over every unskipped triangle the window
      // meets, makes intersect hit exactly when occluded does; on a true miss this costs
      // one more traversal.
      best = std::visit([&](const auto& q) { return closest_exact(ray, ray3, q, skip); }, *query);
    }
    if (!best) return Hit{};
    return make_hit(ray, *best);
  }

  /// A hit before its barycentrics: triangle, point and t along the ray.
  struct Candidate {
    std::uint32_t id;
    Point3 point;
    double t;
  };

  /// The candidate for `object` = ray3 ∩ triangle `id` (a point, or a segment when the ray
  /// lies in the triangle's plane).
  Candidate candidate(const Ray& ray, const Ray3& ray3, std::uint32_t id,
                      const boost::variant<Point3, Segment3>& object) const {
    // t from the constructed point, by projection on dir (the spec's units), measured from
    // the ray's origin rather than from the tnear point CGAL's ray starts at.
    const Vec3d o = to_double(ray.origin);
    const Vec3d d = to_double(ray.dir);
    const double dd = dot(d, d);
    const auto param = [&](const Point3& p) { return dot(Vec3d{p.x(), p.y(), p.z()} - o, d) / dd; };
    Candidate c{id, Point3(), 0.0};
    if (const Point3* p = boost::get<Point3>(&object)) {
      c.point = *p;
      c.t = param(c.point);
    } else {
      // A segment: the hit is its end nearer the origin.
      const Segment3& s = boost::get<Segment3>(object);
      const double t0 = param(s.source());
      const double t1 = param(s.target());
      c.point = t0 <= t1 ? s.source() : s.target();
      c.t = std::min(t0, t1);
    }
    // A ray leaving a surface without a skip rule hits it where it starts, but the
    // constructed point strays by an ulp or so (t ≈ 1e-17, not 0). An exact test decides
    // whether the window's start lies on the triangle; then the hit is exactly there.
    if (Kernel::Do_intersect_3()(ray3.source(), triangles_[id])) {
      c.point = ray3.source();
      c.t = static_cast<double>(ray.tnear);
    }
    return c;
  }

  /// The closest hit among all unskipped triangles the query meets by exact predicates:
  /// then a hit exists, and its constructed t is only clamped into the window.
  template <class Q>
  std::optional<Candidate> closest_exact(const Ray& ray, const Ray3& ray3, const Q& query,
                                         const SkipRule& skip) const {
    UnskippedPrimitives<Q> traits(tree_.traits(), skip);
    tree_.traversal(query, traits);
    std::optional<Candidate> best;
    for (const std::uint32_t id : traits.found()) {
      const Candidate c = construct_hit(ray, ray3, query, id);
      if (!best || c.t < best->t) best = c;
    }
    return best;
  }

  /// The hit of a window on a triangle that the exact predicates say it meets.
  template <class Q>
  Candidate construct_hit(const Ray& ray, const Ray3& ray3, const Q& query, std::uint32_t id) const {
    if constexpr (!std::is_same_v<Q, Point3>) {
      if (const auto object = CGAL::intersection(query, triangles_[id])) return candidate(ray, ray3, id, *object);
    }
    // CGAL 5.5's Ray_3 ∩ Triangle_3 decides which way the ray heads with
    // orientation(a, b, c, a + dir), a point it constructs in double: for a ray nearly
    // parallel to the plane that can flip, and the construction then returns nothing
    // although do_intersect (which uses the ray's own two points) says yes. Segment_3 ∩
    // Triangle_3 tests the given points only. For this rare case, the line's crossing of
    // the triangle's plane in double, clamped into the window (tnear when parallel).
    const Triangle& tri = mesh_.triangles[id];
    const Vec3d a = to_double(mesh_.positions[tri[0]]);
    const Vec3d n = cross(to_double(mesh_.positions[tri[1]]) - a, to_double(mesh_.positions[tri[2]]) - a);
    const Vec3d o = to_double(ray.origin);
    const Vec3d d = to_double(ray.dir);
    const double nd = dot(n, d);
    const double t_plane = nd != 0.0 ? dot(n, a - o) / nd : static_cast<double>(ray.tnear);
    const double t = std::clamp(t_plane, static_cast<double>(ray.tnear), static_cast<double>(ray.tfar));
    const Vec3d p = o + d * t;
    return Candidate{id, Point3(p.x, p.y, p.z), t};
  }

  /// The hit of a candidate, with barycentrics computed in double.
  Hit make_hit(const Ray& ray, const Candidate& hit_at) const {
    const std::uint32_t id = hit_at.id;
    const Point3& p = hit_at.point;
    const double t = hit_at.t;
    const Triangle& tri = mesh_.triangles[id];
    const Vec3d a = to_double(mesh_.positions[tri[0]]);
    const Vec3d b = to_double(mesh_.positions[tri[1]]);
    const Vec3d c = to_double(mesh_.positions[tri[2]]);
    // p - a = u (b - a) + v (c - a); crossing with one edge isolates the other coefficient
    // times the normal n, and projecting on n gives it. Unlike normal equations, this needs
    // no squared edge lengths; |n|² ≥ 1e-180 for float inputs, so no underflow.
    const Vec3d e1 = b - a;
    const Vec3d e2 = c - a;
    const Vec3d w = Vec3d{p.x(), p.y(), p.z()} - a;
    const Vec3d n = cross(e1, e2);
    const double nn = dot(n, n);
    Hit hit;
    hit.triangle = id;
    // The constructed point's t can stray past the window by rounding; the exact hit lies
    // inside it, so clamp (also after the cast: a double inside may round to a float outside).
    hit.t = std::clamp(static_cast<float>(t), ray.tnear, ray.tfar);
    hit.u = static_cast<float>(dot(cross(w, e2), n) / nn);
    hit.v = static_cast<float>(dot(cross(e1, w), n) / nn);
    return hit;
  }

  const Mesh& mesh_;
  std::vector<Triangle3> triangles_;  // indexed by our triangle id; zero-area ones too, never in the tree
  std::uint32_t single_id_ = kInvalid;
  Tree tree_;
};

}  // namespace

std::unique_ptr<Tracer> make_cgal_tracer(const Mesh& mesh) { return std::make_unique<CgalTracer>(mesh); }

}  // namespace quadvis::check
