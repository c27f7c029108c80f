#pragma once
/// \file Line of sight (SPEC.md §Definitions): is segment p→q blocked by the mesh, and if so
/// where first and by which triangle; and every observer against every target, streamed.

#include <quadvis/ao.hpp>  // ProgressFn
#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <vector>

namespace quadvis {

/// A sight line from `from` to `to`.
struct Segment {
  Vec3f from, to;
};

/// The default --epsilon: 1e-6 × the diagonal of the mesh's bounding box. Small enough not to
/// hide a real blocker, large enough (≈16 float ulps at the mesh's scale) to absorb the rounding
/// of a hit at an endpoint that lies on the surface.
float default_epsilon(const Mesh& mesh);

/// Throws InputError "--epsilon must be …" unless epsilon is finite and ≥ 0 (so a command can
/// refuse a bad value before it reads the mesh).
void check_epsilon(float epsilon);

/// `epsilon` when given (check_epsilon), else default_epsilon(mesh).
float resolve_epsilon(std::optional<float> epsilon, const Mesh& mesh);

/// False when to − from overflows float (coordinates near ±3.4e38): such a segment has no ray.
/// Callers check their inputs with it before tracing; the queries below require it.
bool segment_is_traceable(const Segment& s);

/// The two rays that answer segment s, one from each end to just past the middle: `from_start`
/// has origin `from` and dir `to − from`, `from_end` origin `to` and dir `from − to`, both with
/// [tnear, tfar] = [ε/L, ½ + kHalfOverlap] for L = |to − from|, so hits within ε of either end
/// are ignored and the halves overlap by a hair (no blocker at the middle slips between them).
///
/// Why two rays, not one over [ε/L, 1 − ε/L]: a tracer computes t relative to the ray's origin,
/// so a hit at the far end of a long segment is rounded to a few ulp(L) — more than the default
/// ε once L is several mesh diagonals (a unit sphere's own vertices, seen from 30 radii, were
/// blocked 3% of the time) — and a target on the surface would be blocked by its own triangle.
/// With every end a ray origin, a hit at an end is at t ≈ 0, rounded to the coordinates' ulp only.
/// nullopt when L ≤ 2ε (a zero-length segment included): no window is left, and such a segment
/// is visible by definition.
struct SegmentRays {
  Ray from_start, from_end;
};
inline constexpr float kHalfOverlap = 0x1p-20f;  ///< ≫ the rounding of t = ½ (2^-25), ≪ ½
std::optional<SegmentRays> segment_rays(const Segment& s, float epsilon);

struct LosOptions {
  std::optional<float> epsilon;  ///< distance ignored at both ends; default: default_epsilon(mesh)
  ProgressFn progress;           ///< optional; (segments done, segments total)
  /// all_pairs_line_of_sight only: at most this many answers are held at once (at least one
  /// observer's row is, whatever this says). Small values are for tests of the streaming.
  std::size_t max_pairs_in_memory = std::size_t(1) << 22;
};

/// The answer for one segment.
struct LosAnswer {
  bool visible = true;
  float distance = std::numeric_limits<float>::quiet_NaN();  ///< |hit − from| when blocked, NaN when visible
  Vec3f point;                                               ///< the first hit when blocked
  std::uint32_t triangle = kInvalid;                         ///< the first hit's triangle when blocked
};

struct LosResult {
  std::vector<LosAnswer> answers;  ///< one per segment, in order
  std::uint64_t traced = 0;        ///< segments traced (those shorter than 2ε need no ray)
  std::uint64_t rays = 0;          ///< rays traced: 1 a segment blocked in its first half, 2 a visible one, 3 otherwise
  std::uint64_t visible = 0;       ///< segments visible
  float epsilon = 0;               ///< the ε used
};

/// Each segment's answer: visible, or the closest hit to `from` in its ε window (ties: the lower
/// triangle id, as every tracer breaks them). Traced as segment_rays, the half at `from` first;
/// the half at `to` only when that one is clear; when only the half at `to` is blocked, a third
/// ray from `from` over that half finds the hit closest to `from`.
/// Multi-threaded with TBB; the same answers for any thread count.
/// Precondition: every segment_is_traceable.
LosResult line_of_sight(const Tracer& tracer, const Mesh& mesh, std::span<const Segment> segments,
                        const LosOptions& options);

struct AllPairsResult {
  std::vector<std::int32_t> sees;     ///< per observer: targets it sees
  std::vector<std::int32_t> seen_by;  ///< per target: observers that see it
  std::uint64_t pairs = 0;            ///< observers × targets
  std::uint64_t traced = 0;           ///< pairs traced (those closer than 2ε need no ray)
  std::uint64_t rays = 0;             ///< rays traced: 1 a pair blocked in the observer's half, else 2
  std::uint64_t visible = 0;          ///< visible pairs
  float epsilon = 0;
};

/// Called once per observer, in observer order, on the calling thread: row[t] = 1 when the
/// observer sees target t. The span is valid only during the call.
using AllPairsRowFn = std::function<void(std::size_t observer, std::span<const std::uint8_t> row)>;

/// Segment observer→target for every pair (any-hit queries: only visibility is asked), in blocks
/// of whole observer rows of at most options.max_pairs_in_memory answers: neither the rays nor the
/// answers of all pairs are ever held at once, so 10,000 × 10,000 runs in a few MB.
/// Precondition: every observer–target segment_is_traceable. Same results for any thread count.
AllPairsResult all_pairs_line_of_sight(const Tracer& tracer, const Mesh& mesh, std::span<const Vec3f> observers,
                                       std::span<const Vec3f> targets, const LosOptions& options,
                                       const AllPairsRowFn& on_row = {});

}  // namespace quadvis
