#pragma once
/// \file Pictures of meshes and results, ray traced through any Tracer: primary rays (closest
/// hit) through a pinhole camera, shaded by a per-vertex (or per-polygon) scalar array through a
/// colour map, or — for a plain mesh — by per-pixel ambient occlusion and a soft head light;
/// sight lines and points drawn over it, depth-tested against the surface; a small colour bar.
/// Plain types only: the PNG file is written at the edge (png.hpp).

#include <quadvis/ao.hpp>  // ProgressFn
#include <quadvis/mesh.hpp>
#include <quadvis/tracer.hpp>

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace quadvis::render {

/// An 8-bit sRGB colour.
struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
  friend constexpr bool operator==(const Rgb8&, const Rgb8&) = default;
};

/// An RGB8 image: rows from the top, 3 bytes a pixel.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgb(std::size_t(w) * std::size_t(h) * 3, 0) {}
  Rgb8 at(int x, int y) const {
    const std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
  void set(int x, int y, Rgb8 c) {
    const std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3;
    rgb[i] = c.r;
    rgb[i + 1] = c.g;
    rgb[i + 2] = c.b;
  }
};

/// Image size limits: a side of at most kMaxSide pixels and at most kMaxPixels in all
/// (the renderer holds about 20 bytes a pixel: 1.3 GB at the limit).
inline constexpr long long kMaxSide = 16384;
inline constexpr long long kMaxPixels = 1LL << 26;
/// Throws InputError "--width must be …" / "--height must be …" / "W x H pixels is more than …".
void check_image_size(long long width, long long height);

/// A pinhole camera: at `eye`, looking at `target`, `up` giving the image's vertical (it need
/// not be orthogonal to the view direction, only not parallel to it), `fov_degrees` the vertical
/// field of view.
struct Camera {
  Vec3f eye{0, -1, 0}, target{0, 0, 0}, up{0, 0, 1};
  float fov_degrees = 40.0f;
};
/// Throws InputError naming the problem: eye == target, up zero or parallel to the view
/// direction, non-finite coordinates, fov outside (0, 180).
void check_camera(const Camera& camera);

/// The three-quarter view of `points` (the mesh's vertices, line ends, markers): from
/// `azimuth_degrees` to the side of the front (positive: to the right) and `elevation_degrees`
/// above it (`up` the world's up axis; the front is the −y side for +z up, the +z side
/// otherwise), aimed so that the points' image is centred, at the distance where every point
/// fits the picture with a margin. No points or one point: a unit box around it.
Camera auto_camera(std::span<const Vec3f> points, Vec3f up, float fov_degrees, float aspect,
                   float azimuth_degrees = 35.0f, float elevation_degrees = 25.0f);

/// Pixel ↔ ray for one camera and image size. t along a primary ray is the view depth
/// (the direction's component along the view axis is 1).
class Projection {
public:
  Projection(const Camera& camera, int width, int height);
  /// The ray through image point (x, y) (pixel (i, j) covers [i, i+1) × [j, j+1), y down).
  Ray primary(float x, float y) const;
  /// View depth of p (≤ 0: at or behind the eye).
  float depth(Vec3f p) const;
  /// The image point of p, for depth(p) > 0.
  void project(Vec3f p, float& x, float& y) const;
  Vec3f eye() const { return eye_; }
  Vec3f forward() const { return w_; }
  /// Towards the head light: from the camera, a little above and left of it, so that faces
  /// turned alike to the view still differ.
  Vec3f light() const;

private:
  Vec3f eye_, w_, r_, u_;
  float sx_, sy_;  ///< image-plane half extents at depth 1
  int width_, height_;
};

/// Colour maps over t in [0, 1] (clamped): `grey` from near-black to near-white (AO),
/// `viridis` (perceptually uniform, readable in grey and by colour-blind viewers; linear
/// between nine stops of the matplotlib map). NaN gives kNanColour.
enum class ColourMap { grey, viridis };
inline constexpr Rgb8 kNanColour{190, 120, 150};
Rgb8 map_colour(ColourMap map, float t);

/// The pixels at the right edge of a `width` × `height` picture that the colour bar and its
/// labels take (so a camera can keep the subject out of them).
int colour_bar_width(int width, int height);

/// The background at row y of an image `height` tall: a dark vertical gradient.
Rgb8 background(int y, int height);

/// A scalar array to colour the surface by: one value per vertex (interpolated across each
/// triangle with the hit's barycentrics) or, with per_polygon, per polygon of the mesh.
struct ScalarField {
  std::string name;
  std::vector<float> values;
  bool per_polygon = false;
  ColourMap map = ColourMap::viridis;
  float lo = 0, hi = 1;  ///< value mapped to the bottom and top of the colour map
};

/// A sight line drawn over the surface: depth-tested against it, antialiased, `width` pixels
/// wide, blended with `opacity`.
struct Line {
  Vec3f from, to;
  Rgb8 colour;
  float width = 1.5f;
  float opacity = 1.0f;
};

/// A point drawn as a disc of `radius` pixels, depth-tested.
struct Marker {
  Vec3f at;
  Rgb8 colour;
  float radius = 3.0f;
};

struct RenderOptions {
  int width = 1024, height = 768;
  Camera camera;
  /// Shading without a field: `ao_samples` AO rays a pixel (cosine-weighted around the
  /// surface normal facing the camera, Hammersley set rotated per pixel), reaching at most
  /// `ao_distance` (infinity: unlimited).
  unsigned ao_samples = 16;
  float ao_distance = std::numeric_limits<float>::infinity();
  /// aa × aa primary rays a pixel (stratified, jittered per pixel); the AO rays are shared
  /// out among them.
  unsigned aa = 2;
  std::uint64_t seed = 1;
  const ScalarField* field = nullptr;  ///< optional: colour by this instead of AO
  bool colour_bar = true;              ///< with a field: a bar of its map and range on the right
  std::vector<Line> lines;
  std::vector<Marker> markers;
  ProgressFn progress;                 ///< optional; (pixels done, pixels total)
};

struct RenderResult {
  Image image;
  std::uint64_t primary_rays = 0, ao_rays = 0;
  std::uint64_t surface_pixels = 0;  ///< pixels where a primary ray hit the surface
};

/// Renders `mesh` through `tracer` (built over that mesh; null when the mesh has no triangles:
/// then only the lines and markers are drawn). Multi-threaded with TBB over fixed tiles, every
/// pixel seeded from (seed, pixel): the same bytes for any thread count.
/// Throws InputError for a bad size or camera (check_image_size, check_camera), or a field
/// whose size does not match the mesh.
RenderResult render(const Tracer* tracer, const Mesh& mesh, const RenderOptions& options);

}  // namespace quadvis::render
