#pragma once
/// \file The cross-check against the oracle (SPEC.md "cross-check every answer against CGAL's
/// AABB_tree"): the CGAL tracer itself, a comparison of two tracers on identical rays with
/// every disagreement classified as grazing (explained by floating-point rounding near an edge,
/// a vertex or the end of the ray's window) or genuine (a wrong answer), and the ray sets
/// `quadvis check` traces. Implemented in lib/src/check, the only place CGAL types appear;
/// this header shows none of them.

#include <quadvis/ao.hpp>
#include <quadvis/mesh.hpp>
#include <quadvis/ray.hpp>
#include <quadvis/tracer.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

namespace quadvis::check {

/// A tracer answering through CGAL's AABB_tree: `occluded` via do_intersect (exact
/// predicates; a ray when tfar is unlimited, a segment otherwise), `intersect` via
/// first_intersection with a skip functor for the self-intersection rule (ray.hpp).
/// Zero-area triangles are kept out of the tree. The mesh must outlive the tracer.
std::unique_ptr<Tracer> make_cgal_tracer(const Mesh& mesh);

// ---------------------------------------------------------------------------------------------
// Classification of a disagreement

/// The unit roundoff of float, u = 2^-24: every float operation is exact to within u·|result|.
inline constexpr double kFloatUnitRoundoff = 0x1p-24;

/// k of the grazing tolerance tol = k · u · M (see proximity()): how many float ulps of the
/// largest magnitude involved a watertight float test (Woop, Benthin & Wald 2013, as in
/// geometry/triangle_watertight.hpp) may be off. Derivation, first order in u, with every
/// input a float and M the magnitude of proximity():
///   A = a − o                     rounds by u·|A| ≤ 2uM per component (|a|, |o| ≤ M);
///   s = d_kx / d_kz, |s| ≤ 1      rounds by u (kz is the dominant axis);
///   Ax = A_kx − s·A_kz            inherits 2uM + 2uM, and rounds s, the product and the
///                                 difference: 2·2uM + 4uM (|Ax| ≤ 4M) — in all ≤ 12uM;
///   U = Cx·By − Cy·Bx             two products and a difference round by ≤ 4u·|B|·|C|/|B − C|
///                                 in distance terms, ≤ 16uM where the ray is near the edge
///                                 (|B|, |C| ≲ |B − C| there, both ≤ 4M).
/// A sign of U, V or W — the only thing that decides hit or miss — can therefore come out wrong
/// only where the sheared ray lies within ≈ 28uM of an edge line, and the distance measured
/// here (orthogonal to the ray) never exceeds the sheared one (the shear stretches the plane
/// orthogonal to the ray by 1 to √3). t = T/det rounds within the same bound where it decides
/// the window. The exactly-zero fallback in double and the oracle's double construction of its
/// query points (relative 2^-53) add nothing at this scale. k = 32 covers the ≈ 28 with a
/// margin of rounding; typical errors are a few ulps, and 32 ulps of M is still far too little
/// to hide a lost triangle (a dropped triangle is missed across its whole interior).
inline constexpr double kGrazingUlps = 32.0;

/// Which answer of the two tracers differs, most severe first: occluded() (hit or not),
/// the closest triangle of intersect(), or only its t.
enum class DisagreementKind { occlusion, closest_triangle, t };
/// grazing: within the floating-point tolerance of an edge, a vertex or the window's end of the
/// triangle that one tracer hit and the other did not (the "contested" triangle); genuine: not.
enum class Classification { grazing, genuine };
/// What explains a grazing disagreement on the contested triangle: the ray passes within
/// tolerance of a vertex or of the inside of an edge (where its crossing lies in the window),
/// an end of the window lies within tolerance of the triangle (hit or miss hangs on t's
/// rounding), or — for a t difference, or two hits whose order may have flipped — the hit
/// points lie within tolerance of each other measured across the triangle's plane (an
/// oblique ray turns a rounding-sized offset from the plane into a large t difference).
/// none: no contested triangle is known.
enum class Feature { none, vertex, edge, window_end, oblique };

const char* kind_name(DisagreementKind kind);         ///< "occlusion", "closest_triangle", "t"
const char* classification_name(Classification c);    ///< "grazing", "genuine"
const char* feature_name(Feature feature);            ///< "none", "vertex", "edge", "window_end", "oblique"

/// How near a ray passes to what decides whether it hits one triangle, in double from the
/// float inputs (every float converts exactly; the double rounding, 2^-53 relative, is far
/// below the tolerance).
struct Proximity {
  std::uint32_t triangle = kInvalid;
  /// The smallest distance that can flip hit or miss, with `nearest` saying what it is to:
  /// - vertex/edge: from the ray's line to the triangle's outline, measured orthogonally to
  ///   the ray (the ray seen end-on is a point, the triangle a polygon: the point's distance
  ///   to the polygon's outline, from inside or outside), counted only where that closest
  ///   approach lies in the window [tnear, tfar] (within the tolerance);
  /// - window_end: from the window's end point (o + tnear·dir, or o + tfar·dir when finite)
  ///   to the triangle;
  /// - oblique: see t_proximity().
  double distance = std::numeric_limits<double>::infinity();
  Feature nearest = Feature::none;
  /// The outline distance alone, wherever along the ray (for reports).
  double edge_distance = std::numeric_limits<double>::infinity();
  /// M = max |coordinate| over the triangle's vertices and the ray's origin, plus
  /// max |coordinate| of t·dir at the hit: the scale of every float rounding involved.
  double magnitude = 0.0;
  /// distance / magnitude: grazing when ≤ k · 2^-24.
  double relative() const {
    return magnitude > 0 ? distance / magnitude : std::numeric_limits<double>::infinity();
  }
  /// The same in units of u·M (float ulps of the magnitude): grazing when ≤ k.
  double ulps() const { return relative() / kFloatUnitRoundoff; }
};

/// How near `ray` passes to the outline of triangle `triangle` and how near its window's
/// ends lie to it. `t_hit` is the t a tracer reported on it (NaN when unknown; then the
/// closest approach to the outline stands in for the magnitude's t·dir).
/// Precondition: triangle < mesh.triangle_count().
Proximity proximity(const Mesh& mesh, const Ray& ray, std::uint32_t triangle,
                    double t_hit = std::numeric_limits<double>::quiet_NaN());

/// For two hits of `ray` on the same triangle at t_a and t_b: their points' distance measured
/// along the triangle's normal, |t_a − t_b| · |n̂ · dir| (Feature::oblique). The watertight
/// test's t is a weighted mean of the vertices' distances along the ray with rounded
/// weights, so its error is a rounding-sized offset across the plane divided by the
/// cosine between ray and plane: measured across the plane, it is again a few u·M.
Proximity t_proximity(const Mesh& mesh, const Ray& ray, std::uint32_t triangle, double t_a, double t_b);

/// grazing when p.ulps() ≤ grazing_ulps (the ray is within k·u·M of what decides the
/// answer), else genuine. A Proximity without a triangle is genuine.
Classification classify(const Proximity& p, double grazing_ulps = kGrazingUlps);

// ---------------------------------------------------------------------------------------------
// Comparing two tracers

/// Hits with |cos(normal, dir)| at least this (the ray at least ≈ 5.7° off the triangle's
/// plane) count as steep for Agreement::max_t_rel_error_steep.
inline constexpr double kSteepCosine = 0.1;

struct CompareOptions {
  /// t agrees when |t_f − t_o|·|dir| ≤ this · D, D = the larger of |t|·|dir| and the distance
  /// from the origin to the farthest vertex of the triangles hit: the scale of the watertight
  /// test's arithmetic (it works on vertices minus origin). For triangles small next to their
  /// distance, D ≈ t·|dir| and this is the plain |Δt|/t; it differs for hits near the
  /// origin on large triangles, where t is only accurate to a few u·D.
  double t_relative_tolerance = 1e-5;
  double tie_relative_tolerance = 1e-6;  ///< different triangles at t this close (same measure) are a tie
  double grazing_ulps = kGrazingUlps;    ///< k of the grazing tolerance
  std::size_t max_worst = 20;            ///< how many disagreements Agreement::worst keeps
  std::size_t chunk = 1024;              ///< rays per parallel task
  ProgressFn progress;                   ///< optional: rays traced so far (through both tracers, both queries)
};

/// One ray on which the tracers disagree, with both answers.
struct Disagreement {
  std::size_t ray = 0;  ///< index into the rays compared
  Ray query;            ///< the ray itself
  DisagreementKind kind = DisagreementKind::occlusion;  ///< the most severe difference
  Classification classification = Classification::genuine;
  bool fast_occluded = false, oracle_occluded = false;
  Hit fast_hit, oracle_hit;
  /// The triangle one tracer hit and the other did not (the nearer of the two closest hits,
  /// or the hit of the tracer that says occluded); kInvalid when none is known, e.g. a tracer
  /// reporting occlusion without any closest hit.
  Proximity contested;
  /// contested.relative(): distance to the nearest edge, vertex or window end over M.
  double distance_to_edge_relative = std::numeric_limits<double>::infinity();
  double t_relative_error = 0.0;  ///< of the two closest hits, when both hit (CompareOptions' measure)
};

/// How the answers of two tracers compare on one set of rays.
struct Agreement {
  std::size_t rays = 0;
  std::size_t occlusion_agree = 0;  ///< occluded() equal
  std::size_t closest_agree = 0;    ///< intersect(): both miss, same triangle, or a tie
  std::size_t ties = 0;             ///< of closest_agree: different triangles at the same t
  std::size_t t_agree = 0;          ///< intersect(): both miss, or both hit within t_relative_tolerance
  std::size_t grazing = 0;          ///< rays with a disagreement classified grazing
  std::size_t genuine = 0;          ///< rays with a disagreement classified genuine
  /// The largest relative t difference (CompareOptions' measure) where both tracers name the
  /// same closest triangle (or a tie): how accurate the fast tracer's t is.
  double max_t_rel_error = 0.0;
  /// The same over the hits that meet their triangle steeply, |cos(normal, dir)| ≥
  /// kSteepCosine: the t accuracy away from grazing angles, where a float t is ill-conditioned
  /// (t_proximity()) and max_t_rel_error can exceed the t tolerance without any error.
  double max_t_rel_error_steep = 0.0;
  /// Wall-clock seconds of each tracer's pass over the rays (parallel): occluded, then intersect.
  double fast_occluded_seconds = 0.0, fast_intersect_seconds = 0.0;
  double oracle_occluded_seconds = 0.0, oracle_intersect_seconds = 0.0;
  /// Up to max_worst disagreements, worst first: genuine before grazing, then farther from an
  /// edge (larger distance_to_edge_relative), then larger t error, then lower ray index.
  std::vector<Disagreement> worst;

  std::size_t disagreements() const { return grazing + genuine; }
  double fast_seconds() const { return fast_occluded_seconds + fast_intersect_seconds; }
  double oracle_seconds() const { return oracle_occluded_seconds + oracle_intersect_seconds; }
};

/// Traces `rays` through `fast` and through `oracle`, with both occluded() and intersect()
/// (each tracer's passes parallel with TBB over chunks, in the caller's arena), and compares
/// ray by ray. Closest triangles agree when equal, or when different at t equal within
/// tie_relative_tolerance (both are hit: the watertight tie rule picks the lowest id, the
/// oracle any). Every disagreeing ray is classified (classify()) by its contested triangle:
/// - occlusion: the closest hit of the tracer that says occluded — grazing when the ray
///   passes within tolerance of its outline or a window end lies within tolerance of it;
/// - closest_triangle: the nearer of the two hits — the same test, or (Feature::oblique)
///   the two hits so close along the ray that the rounding of t on the nearer triangle,
///   tol across its plane, i.e. tol / cos along the ray, could swap their order;
/// - t (same triangle): the two hit points within tolerance of each other measured across
///   the triangle's plane (t_proximity());
/// else genuine. Deterministic for any thread count (except the timings). Both tracers must
/// be thread-safe.
Agreement compare_tracers(const Tracer& fast, const Tracer& oracle, const Mesh& mesh, std::span<const Ray> rays,
                          const CompareOptions& options = {});

/// Adds `part` (compared on rays numbered from `ray_offset` in a larger set) into `total`:
/// counts and times summed, maxima kept, worst lists merged in worst-first order and cut to
/// max_worst.
void accumulate(Agreement& total, const Agreement& part, std::size_t ray_offset, std::size_t max_worst);

// ---------------------------------------------------------------------------------------------
// The rays of `quadvis check`

/// The three families of rays `check` traces.
enum class RayFamily { ao, segments, aimed };
inline constexpr std::array<RayFamily, 3> kRayFamilies{RayFamily::ao, RayFamily::segments, RayFamily::aimed};
const char* family_name(RayFamily family);  ///< "ao", "segments", "aimed"

struct CheckRayOptions {
  std::size_t rays = 300000;  ///< in all, split evenly over the families (remainder to the first)
  std::uint64_t seed = 1;
  unsigned ao_samples = 64;   ///< AO directions per vertex (raised when the mesh has too few vertices)
};

/// The rays of each family, concatenated: family f is rays[begin[f] .. begin[f + 1]).
struct CheckRays {
  std::vector<Ray> rays;
  std::array<std::size_t, kRayFamilies.size() + 1> begin{};
  std::span<const Ray> family(RayFamily f) const {
    const auto i = static_cast<std::size_t>(f);
    return std::span<const Ray>(rays).subspan(begin[i], begin[i + 1] - begin[i]);
  }
};

/// The check's rays, from options.seed alone (same mesh, same options: same rays):
/// - ao: the rays `quadvis ao` traces (AoRayGenerator: cosine-weighted hemisphere, skip rule of
///   the source vertex, unbounded) from a random subset of the vertices that cast rays;
/// - segments: p → q (tnear 0, tfar 1) with p and q uniform in the bounding box grown by a
///   quarter of its size on every side;
/// - aimed: unbounded rays from random points on a sphere of twice the bounding-box diagonal
///   around its centre, aimed exactly (as far as float allows) at a random vertex or edge
///   midpoint of a random non-degenerate triangle: the rays that test watertightness.
/// A family that cannot be made (no vertex casts rays, no non-degenerate triangle) is empty.
/// Throws std::invalid_argument when options.ao_samples is 0.
CheckRays make_check_rays(const Mesh& mesh, const CheckRayOptions& options);

}  // namespace quadvis::check
