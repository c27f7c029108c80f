#pragma once
/// \file Generated meshes with known answers: the analytic scenes of the tests and of data/.
/// All are built in code, deterministic (same arguments, same bytes), with consistent winding:
/// outward for closed meshes, up (+z) for planes and floors, towards the open side for the open
/// box and the well. Seams share their vertices (no position appears twice), so closed scenes are
/// watertight: every edge in exactly two triangles. Quads stay quads in the polygon arrays; the
/// triangles are their fan split from the first vertex, as Mesh::add_polygon makes it.
/// `normals` is left empty; `diagnostics` is filled by diagnose().
/// Every function throws std::invalid_argument for sizes that make no meaningful mesh.

#include <quadvis/mesh.hpp>

namespace quadvis::scenes {

/// Flat square [0,size]² in the plane z = 0, n×n quads split into 2n² triangles, normal +z.
/// (n+1)² vertices, vertex (i, j) at index j·(n+1)+i; the far corner is exactly (size, size, 0).
Mesh grid_plane(unsigned n, float size = 1.0f);
/// Closed torus around the z axis: major radius R, minor radius r (R > r > 0, so it does not cut
/// itself), nu×nv quads → 2·nu·nv triangles, nu·nv vertices (index i·nv + j, i around z), outward.
Mesh torus(float R, float r, unsigned nu, unsigned nv);
/// Closed convex sphere: icosahedron subdivided `levels` times (at most 10), projected to
/// radius r, outward. 10·4^levels + 2 vertices, 20·4^levels triangles (each its own polygon).
Mesh icosphere(unsigned levels, float r = 1.0f);
/// Open box: unit cube [0,1]³ without its top face (z = 1), n×n quads per side, normals inward.
/// 5n²+2n+1 vertices, 10n² triangles; the only boundary is the rim of the missing top.
Mesh open_box(unsigned n);
/// Floor z = 0 on [-1,1]×[0,1] (2n×n square quads, normal +z) and a wall x = 0 over y∈[0,1],
/// z∈[0,1] (n×n quads, normal +x); the wall's foot vertices are the floor's, so its n foot edges
/// are each in three triangles (non-manifold on purpose: no crack under the wall).
///
/// Known answer: a floor point at distance d > 0 from the foot, at y0 ∈ (0,1), normal +z, has
///   AO = 1 − C(d, y0) − C(d, 1 − y0),  C(a, b) = [atan(b/a) − a/√(a²+1)·atan(b/√(a²+1))] / 2π,
/// (1 minus the view factor to the wall rectangle), on either side of the wall, and AO → 0.5 as
/// d → 0; e.g. d = 1/16, y0 = 0.5 gives 0.548774. The same formula with d the height z gives a
/// wall point's AO (normal +x, seeing the floor's x > 0 half). The foot vertices themselves are
/// not the place to measure: a ray leaving a point of the wall's plane never meets the wall
/// again, so their AO is 1.
Mesh floor_with_wall(unsigned n);
/// Cylindrical well of radius r and depth h, open at the top (z = h), closed at the bottom
/// (z = 0) by a disc, ground ring out to 2r at z = h; `segments` around. The centre vertex
/// of the bottom (index 0) sees the sky with AO r²/(r²+h²) for a round mouth.
///
/// Layout: vertex 0 is the bottom centre; then rings of `segments` vertices (angle 2πj/segments,
/// radius r on the mouth circle): the bottom rim (z = 0), the wall rings up to the mouth (z = h),
/// then the ground rings out to 2r; rings are spaced about like the segments (roughly square
/// quads). The bottom is a triangle fan around vertex 0 (normal +z), the wall faces the axis, the
/// ground faces +z. The mouth is the regular polygon inscribed in the circle, so the exact AO at
/// vertex 0 is slightly below r²/(r²+h²): with N = segments and cos γ = (r² cos(2π/N) + h²)/(r²+h²),
///   AO = N·γ·r²·sin(2π/N) / (2π·(r²+h²)·sin γ)      (N = 64, r = h: 0.499598 instead of 0.5).
Mesh well(float r, float h, unsigned segments);
/// A "city block": a ground plane [0,size]² (n×n quads) with k×k closed boxes of varying
/// heights on it (deterministic from the indices). n ≥ 3k: the ground is cut into k×k districts
/// of about n/k cells, each with a box leaving one cell of street on every side, of height
/// 1 + (7i + 3j + 2ij) mod (2⌊n/k⌋) cells. Boxes have walls and a top; they stand on the ground
/// and share its vertices along their foot (the ground under them is left out), so the block is
/// one crack-free manifold surface whose only boundary is the ground's outline.
Mesh city_block(unsigned k, float size = 10.0f, unsigned n = 20);
/// Applies p → p·scale + offset to every position (normals unchanged). scale must be positive
/// (a negative one would turn every surface inside out) and offset finite.
void transform(Mesh& mesh, float scale, Vec3f offset = {});

/// Midpoint subdivision, `levels` times: every triangle becomes four, the new vertex of an
/// edge shared by its triangles (so a closed mesh stays closed and crack-free), positions
/// unchanged otherwise — the surface and its area stay the same (each triangle is split in
/// its own plane), only finer. Polygons are subdivided through their triangles; the result is
/// all triangles, 4^levels times as many. Normals are dropped (recomputed downstream).
/// For scaling runs: a real scanned surface at any size. Refuses results beyond 2^31 triangles.
Mesh subdivide(const Mesh& mesh, unsigned levels);

}  // namespace quadvis::scenes
