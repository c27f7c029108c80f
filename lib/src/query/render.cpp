// The renderer: primary rays in tiles through the tracer's batch closest-hit query, shading by
// a scalar field or by per-pixel AO (the tracer's batch any-hit query), then lines, markers and
// the colour bar drawn over the surface in image order.
//
// Determinism: a tile is a fixed block of pixels whose rays depend only on (seed, pixel), and
// every pixel is written by exactly one tile; the sequential drawing passes run in input order.
// So the bytes do not depend on how TBB spreads tiles over threads.
#include <quadvis/error.hpp>
#include <quadvis/render.hpp>

#include "geometry/sampling.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <utility>

namespace quadvis::render {

namespace {

constexpr float kPi = 3.14159265358979323846f;
constexpr int kTile = 16;
constexpr float kCreaseCosine = 0.866f;  // 30°

float clamp01(float x) { return x < 0 ? 0 : (x > 1 ? 1 : x); }
/// int(v) (truncated) within [lo, hi], v clamped first: a point just in front of the near plane
/// projects arbitrarily far off the image, and converting a float outside int's range (or NaN,
/// which gives lo) to int is undefined.
int pixel_coordinate(float v, int lo, int hi) { return v >= float(hi) ? hi : (v > float(lo) ? int(v) : lo); }

struct Rgbf {
  float r = 0, g = 0, b = 0;
};
Rgbf to_float(Rgb8 c) { return {float(c.r) / 255.0f, float(c.g) / 255.0f, float(c.b) / 255.0f}; }
std::uint8_t to_byte(float x) { return std::uint8_t(std::lround(clamp01(x) * 255.0f)); }

/// Linear light to sRGB display value.
float encode_srgb(float x) {
  x = clamp01(x);
  return x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.0f / 2.4f) - 0.055f;
}

std::string format_value(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", double(v));
  return buf;
}

// ------------------------------------------------------------------------------ tiny font
// 3×5 glyphs for the colour bar's numbers: rows top to bottom, bit 2 = left column.
struct Glyph {
  char c;
  std::array<std::uint8_t, 5> rows;
};
constexpr Glyph kGlyphs[] = {
    {'0', {7, 5, 5, 5, 7}}, {'1', {2, 6, 2, 2, 7}}, {'2', {7, 1, 7, 4, 7}}, {'3', {7, 1, 7, 1, 7}},
    {'4', {5, 5, 7, 1, 1}}, {'5', {7, 4, 7, 1, 7}}, {'6', {7, 4, 7, 5, 7}}, {'7', {7, 1, 1, 1, 1}},
    {'8', {7, 5, 7, 5, 7}}, {'9', {7, 5, 7, 1, 7}}, {'.', {0, 0, 0, 0, 2}}, {'-', {0, 0, 7, 0, 0}},
    {'+', {0, 2, 7, 2, 0}}, {'e', {0, 7, 7, 4, 7}}, {'n', {0, 6, 5, 5, 5}}, {'a', {0, 7, 1, 7, 7}},
    {'i', {2, 0, 2, 2, 2}}, {'f', {3, 4, 7, 4, 4}},
};

const Glyph* glyph(char c) {
  for (const Glyph& g : kGlyphs)
    if (g.c == c) return &g;
  return nullptr;
}

class Canvas {
public:
  Canvas(int w, int h) : w_(w), h_(h), px_(std::size_t(w) * std::size_t(h)) {}
  int width() const { return w_; }
  int height() const { return h_; }
  Rgbf& at(int x, int y) { return px_[std::size_t(y) * std::size_t(w_) + std::size_t(x)]; }
  void blend(int x, int y, Rgbf c, float a) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_ || a <= 0) return;
    a = clamp01(a);
    Rgbf& p = at(x, y);
    p.r += (c.r - p.r) * a;
    p.g += (c.g - p.g) * a;
    p.b += (c.b - p.b) * a;
  }
  void fill(int x0, int y0, int x1, int y1, Rgbf c) {
    for (int y = std::max(0, y0); y < std::min(h_, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(w_, x1); ++x) at(x, y) = c;
  }
  /// Text with its top-left corner at (x, y), each font pixel `scale` image pixels.
  void text(int x, int y, const std::string& s, int scale, Rgbf c) {
    for (const char ch : s) {
      if (const Glyph* g = glyph(ch))
        for (int row = 0; row < 5; ++row)
          for (int col = 0; col < 3; ++col)
            if ((g->rows[std::size_t(row)] >> (2 - col)) & 1)
              fill(x + col * scale, y + row * scale, x + (col + 1) * scale, y + (row + 1) * scale, c);
      x += 4 * scale;
    }
  }
  static int text_width(const std::string& s, int scale) { return s.empty() ? 0 : int(s.size()) * 4 * scale - scale; }

  Image quantize() const {
    Image img(w_, h_);
    for (std::size_t i = 0; i < px_.size(); ++i) {
      img.rgb[3 * i] = to_byte(px_[i].r);
      img.rgb[3 * i + 1] = to_byte(px_[i].g);
      img.rgb[3 * i + 2] = to_byte(px_[i].b);
    }
    return img;
  }

private:
  int w_, h_;
  std::vector<Rgbf> px_;
};

// ------------------------------------------------------------------------------ surface pass

struct SurfaceContext {
  const Tracer* tracer;  ///< null when the mesh has no triangles
  const Mesh& mesh;
  const RenderOptions& opt;
  const Projection& proj;
  std::vector<Vec3f> vertex_normals;  ///< for smooth shading; zero where a vertex has none
  std::vector<Vec3f> face_normals;    ///< per tracing triangle
  float ray_offset = 0;               ///< AO ray origins are lifted this far off the surface
  Vec3f light;                        ///< towards the head light: over the camera's left shoulder
};

struct SubHit {
  Hit hit;
  Vec3f point, geometric, shading;  ///< normals face the camera
  Vec3f dir;                        ///< unit primary direction
};

/// Value of the field at a hit.
float field_value(const ScalarField& f, const Mesh& mesh, const Hit& h) {
  if (f.per_polygon) return f.values[mesh.triangle_polygon[h.triangle]];
  const Triangle& t = mesh.triangles[h.triangle];
  return (1.0f - h.u - h.v) * f.values[t[0]] + h.u * f.values[t[1]] + h.v * f.values[t[2]];
}

Rgbf shade_field(const ScalarField& f, float value, float headlight) {
  const float t = (value - f.lo) / (f.hi - f.lo);
  const Rgbf c = to_float(map_colour(f.map, std::isnan(value) ? value : t));
  // A soft head light keeps the shape readable without hiding the values.
  const float k = 0.62f + 0.38f * headlight;
  return {c.r * k, c.g * k, c.b * k};
}

Rgbf shade_ao(float ao, float headlight) {
  // Light warm grey clay under sky light (AO) and a head light, in linear light.
  constexpr Rgbf albedo{0.70f, 0.68f, 0.64f};
  const float light = ao * (0.30f + 0.70f * headlight);
  return {encode_srgb(albedo.r * light), encode_srgb(albedo.g * light), encode_srgb(albedo.b * light)};
}

struct TileStats {
  std::uint64_t primary = 0, ao = 0, surface = 0;
};

TileStats render_tile(const SurfaceContext& ctx, int tx, int ty, Canvas& canvas, std::vector<float>& depth) {
  const RenderOptions& opt = ctx.opt;
  const int x0 = tx * kTile, y0 = ty * kTile;
  const int x1 = std::min(x0 + kTile, opt.width), y1 = std::min(y0 + kTile, opt.height);
  const unsigned aa = opt.aa, per_pixel = aa * aa;
  const int tw = x1 - x0, th = y1 - y0;
  const std::size_t n_pixels = std::size_t(tw) * std::size_t(th);

  std::vector<Ray> rays(n_pixels * per_pixel);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      const std::uint64_t pixel = std::uint64_t(y) * std::uint64_t(opt.width) + std::uint64_t(x);
      const std::size_t base = (std::size_t(y - y0) * std::size_t(tw) + std::size_t(x - x0)) * per_pixel;
      for (unsigned s = 0; s < per_pixel; ++s) {
        const std::uint64_t h = geometry::mix64(opt.seed ^ geometry::mix64(pixel * 64 + s));
        const float jx = geometry::unit_float(h), jy = geometry::unit_float(geometry::mix64(h));
        const float sx = (float(s % aa) + jx) / float(aa), sy = (float(s / aa) + jy) / float(aa);
        rays[base + s] = ctx.proj.primary(float(x) + sx, float(y) + sy);
      }
    }
  std::vector<Hit> hits(rays.size());
  if (!ctx.mesh.triangles.empty()) ctx.tracer->intersect(rays, hits);
  TileStats stats;
  stats.primary = rays.size();

  std::vector<SubHit> sub(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) {
    SubHit& s = sub[i];
    s.hit = hits[i];
    if (!s.hit.hit()) continue;
    const Triangle& t = ctx.mesh.triangles[s.hit.triangle];
    const Vec3f a = ctx.mesh.positions[t[0]], b = ctx.mesh.positions[t[1]], c = ctx.mesh.positions[t[2]];
    const float w0 = 1.0f - s.hit.u - s.hit.v;
    s.point = a * w0 + b * s.hit.u + c * s.hit.v;  // on the triangle, not origin + t·dir
    s.dir = normalize(rays[i].dir);
    Vec3f ng = ctx.face_normals[s.hit.triangle];
    if (dot(ng, s.dir) > 0) ng = ng * -1.0f;
    // Smooth across gentle bends (scans), flat at creases (boxes, CAD): a corner whose vertex
    // normal is more than 30° off the face (a box edge's is 45°) takes the face's normal.
    Vec3f corner[3];
    for (int k = 0; k < 3; ++k) {
      corner[k] = ctx.vertex_normals[t[std::size_t(k)]];
      if (dot(corner[k], ng) < 0) corner[k] = corner[k] * -1.0f;
      if (!(dot(corner[k], ng) >= kCreaseCosine)) corner[k] = ng;
    }
    Vec3f ns = normalize(corner[0] * w0 + corner[1] * s.hit.u + corner[2] * s.hit.v);
    if (!(dot(ns, ng) > 0)) ns = ng;
    s.geometric = ng;
    s.shading = ns;
  }

  // Per-pixel AO without a field: ray i of the pixel's Hammersley set leaves subsample i mod aa².
  std::vector<float> pixel_ao(n_pixels, 1.0f);
  if (!opt.field && opt.ao_samples > 0) {
    std::vector<Ray> ao_rays;
    std::vector<std::uint32_t> owner;  // pixel of each AO ray
    ao_rays.reserve(n_pixels * opt.ao_samples);
    for (std::size_t p = 0; p < n_pixels; ++p) {
      const int x = x0 + int(p % std::size_t(tw)), y = y0 + int(p / std::size_t(tw));
      const std::uint64_t pixel = std::uint64_t(y) * std::uint64_t(opt.width) + std::uint64_t(x);
      for (unsigned i = 0; i < opt.ao_samples; ++i) {
        const SubHit& s = sub[p * per_pixel + i % per_pixel];
        if (!s.hit.hit()) continue;
        Ray r;
        r.origin = s.point + s.geometric * ctx.ray_offset;
        r.dir = ao_direction(s.geometric, i, opt.ao_samples, opt.seed, pixel);
        r.tfar = opt.ao_distance;
        r.skip_triangle = s.hit.triangle;
        ao_rays.push_back(r);
        owner.push_back(std::uint32_t(p));
      }
    }
    std::vector<std::uint8_t> occ(ao_rays.size());
    ctx.tracer->occluded_from_origin(ao_rays, occ);  // each sub-pixel's rays share its hit point
    stats.ao = ao_rays.size();
    std::vector<std::uint32_t> open(n_pixels, 0), cast(n_pixels, 0);
    for (std::size_t k = 0; k < ao_rays.size(); ++k) {
      ++cast[owner[k]];
      open[owner[k]] += occ[k] ? 0u : 1u;
    }
    for (std::size_t p = 0; p < n_pixels; ++p)
      if (cast[p]) pixel_ao[p] = float(open[p]) / float(cast[p]);
  }

  for (std::size_t p = 0; p < n_pixels; ++p) {
    const int x = x0 + int(p % std::size_t(tw)), y = y0 + int(p / std::size_t(tw));
    const Rgbf bg = to_float(background(y, opt.height));
    Rgbf sum;
    float far = 0;
    bool any = false;
    for (unsigned k = 0; k < per_pixel; ++k) {
      const SubHit& s = sub[p * per_pixel + k];
      Rgbf c = bg;
      if (s.hit.hit()) {
        any = true;
        far = std::max(far, s.hit.t);
        const float headlight = std::max(0.0f, dot(s.shading, ctx.light));
        c = opt.field ? shade_field(*opt.field, field_value(*opt.field, ctx.mesh, s.hit), headlight)
                      : shade_ao(pixel_ao[p], headlight);
      } else {
        far = std::numeric_limits<float>::infinity();
      }
      sum.r += c.r;
      sum.g += c.g;
      sum.b += c.b;
    }
    const float inv = 1.0f / float(per_pixel);
    canvas.at(x, y) = {sum.r * inv, sum.g * inv, sum.b * inv};
    depth[std::size_t(y) * std::size_t(opt.width) + std::size_t(x)] = far;
    stats.surface += any ? 1 : 0;
  }
  return stats;
}

// ------------------------------------------------------------------------------ overlays

/// Depth test of an overlay at view depth z against the surface's depth d: a small relative
/// tolerance lets lines whose ends lie on the surface reach it.
bool in_front(float z, float d) { return z <= d * 1.002f; }

void draw_line(Canvas& canvas, const std::vector<float>& depth, const Projection& proj, const Line& line, float near) {
  Vec3f a = line.from, b = line.to;
  float za = proj.depth(a), zb = proj.depth(b);
  if (za <= near && zb <= near) return;
  if (za <= near) {  // clip at the near plane
    a = a + (b - a) * ((near - za) / (zb - za));
    za = near;
  } else if (zb <= near) {
    b = b + (a - b) * ((near - zb) / (za - zb));
    zb = near;
  }
  float ax, ay, bx, by;
  proj.project(a, ax, ay);
  proj.project(b, bx, by);
  const float dx = bx - ax, dy = by - ay;
  const float len = std::sqrt(dx * dx + dy * dy);
  const bool steep = std::fabs(dy) > std::fabs(dx);
  // Walk the major axis one pixel at a time; cover the pixels across it by their distance to
  // the line (perpendicular distance = offset along the minor axis × cos of the slope).
  const float major0 = steep ? ay : ax, major1 = steep ? by : bx;
  const float minor0 = steep ? ax : ay, minor1 = steep ? bx : by;
  const float dmajor = major1 - major0;
  const float cosine = len > 0 ? std::fabs(dmajor) / len : 1.0f;
  const float half = 0.5f * line.width;
  const int limit_major = steep ? canvas.height() : canvas.width();
  const int limit_minor = steep ? canvas.width() : canvas.height();
  const int lo = pixel_coordinate(std::floor(std::min(major0, major1)), 0, limit_major);
  const int hi = pixel_coordinate(std::floor(std::max(major0, major1)), -1, limit_major - 1);
  const Rgbf colour = to_float(line.colour);
  const int spread = int(std::ceil(half + 1.0f));
  for (int m = lo; m <= hi; ++m) {
    const float s = std::fabs(dmajor) > 0 ? clamp01((float(m) + 0.5f - major0) / dmajor) : 0.0f;
    const float minor = minor0 + (minor1 - minor0) * s;
    const float z = 1.0f / ((1.0f - s) / za + s / zb);  // 1/z is linear in image space
    const int c = pixel_coordinate(std::floor(minor), -spread - 1, limit_minor + spread);
    for (int k = c - spread; k <= c + spread; ++k) {
      const float d = std::fabs(float(k) + 0.5f - minor) * cosine;
      const float cover = clamp01(half + 0.5f - d);
      if (cover <= 0) continue;
      const int x = steep ? k : m, y = steep ? m : k;
      if (x < 0 || y < 0 || x >= canvas.width() || y >= canvas.height()) continue;
      if (!in_front(z, depth[std::size_t(y) * std::size_t(canvas.width()) + std::size_t(x)])) continue;
      canvas.blend(x, y, colour, cover * line.opacity);
    }
  }
}

void draw_marker(Canvas& canvas, const std::vector<float>& depth, const Projection& proj, const Marker& m, float near) {
  const float z = proj.depth(m.at);
  if (z <= near) return;
  float cx, cy;
  proj.project(m.at, cx, cy);
  const int r = int(std::ceil(m.radius + 1.0f));
  const Rgbf fill = to_float(m.colour);
  const Rgbf rim{fill.r * 0.25f, fill.g * 0.25f, fill.b * 0.25f};
  const int iy = pixel_coordinate(cy, -r - 1, canvas.height() + r), ix = pixel_coordinate(cx, -r - 1, canvas.width() + r);
  for (int y = iy - r; y <= iy + r; ++y)
    for (int x = ix - r; x <= ix + r; ++x) {
      if (x < 0 || y < 0 || x >= canvas.width() || y >= canvas.height()) continue;
      if (!in_front(z, depth[std::size_t(y) * std::size_t(canvas.width()) + std::size_t(x)])) continue;
      const float d = std::hypot(float(x) + 0.5f - cx, float(y) + 0.5f - cy);
      canvas.blend(x, y, rim, clamp01(m.radius + 1.0f - d));  // a dark rim reads on any colour
      canvas.blend(x, y, fill, clamp01(m.radius - d));
    }
}

void draw_colour_bar(Canvas& canvas, const ScalarField& f) {
  const int w = canvas.width(), h = canvas.height();
  const int bar_w = std::max(6, w / 64), bar_h = std::max(16, int(0.4f * float(h)));
  const int margin = std::max(8, w / 40);
  const int x1 = w - margin, x0 = x1 - bar_w;
  const int y0 = (h - bar_h) / 2, y1 = y0 + bar_h;
  const int scale = std::max(1, h / 200);
  const Rgbf frame{0.85f, 0.85f, 0.85f};
  if (x0 - 1 < 0 || y0 - 1 < 0) return;  // an image too small for a bar
  canvas.fill(x0 - 1, y0 - 1, x1 + 1, y1 + 1, frame);
  for (int y = y0; y < y1; ++y) {
    const float t = 1.0f - (float(y - y0) + 0.5f) / float(bar_h);
    canvas.fill(x0, y, x1, y + 1, to_float(map_colour(f.map, t)));
  }
  const std::string top = format_value(f.hi), bottom = format_value(f.lo);
  const int gap = 2 * scale;
  canvas.text(x0 - gap - Canvas::text_width(top, scale), y0, top, scale, frame);
  canvas.text(x0 - gap - Canvas::text_width(bottom, scale), y1 - 5 * scale, bottom, scale, frame);
}

}  // namespace

// ------------------------------------------------------------------------------ public

void check_image_size(long long width, long long height) {
  for (const auto& [name, v] : {std::pair{"--width", width}, std::pair{"--height", height}}) {
    if (v < 1) throw InputError(std::string(name) + " must be at least 1, got " + std::to_string(v));
    if (v > kMaxSide)
      throw InputError(std::string(name) + " must be at most " + std::to_string(kMaxSide) + ", got " + std::to_string(v));
  }
  if (width * height > kMaxPixels)
    throw InputError(std::to_string(width) + " x " + std::to_string(height) + " = " + std::to_string(width * height) +
                     " pixels is more than the limit of " + std::to_string(kMaxPixels) + " (8192 x 8192)");
}

void check_camera(const Camera& c) {
  if (!is_finite(c.eye) || !is_finite(c.target) || !is_finite(c.up))
    throw InputError("--camera: coordinates must be finite numbers");
  const Vec3f view = c.target - c.eye;
  if (!is_finite(view) || view == Vec3f{}) throw InputError("--camera: the eye and the target are the same point");
  if (c.up == Vec3f{}) throw InputError("--camera: the up vector is zero");
  const Vec3f side = cross(normalize(view), normalize(c.up));
  if (!(length(side) > 1e-6f)) throw InputError("--camera: the up vector is parallel to the view direction");
  if (!(c.fov_degrees > 0 && c.fov_degrees < 180))
    throw InputError("--fov must be more than 0 and less than 180 degrees, got " + format_value(c.fov_degrees));
}

Camera auto_camera(std::span<const Vec3f> points, Vec3f up, float fov_degrees, float aspect, float azimuth_degrees,
                   float elevation_degrees) {
  Aabb box;
  for (const Vec3f& p : points) box.extend(p);
  std::vector<Vec3f> fallback;
  if (box.empty() || box.diagonal() == 0) {  // nothing or a single point: a unit box around it
    const Vec3f c = box.empty() ? Vec3f{} : box.lo;
    for (int k = 0; k < 8; ++k)
      fallback.push_back(c + Vec3f{(k & 1) ? 0.5f : -0.5f, (k & 2) ? 0.5f : -0.5f, (k & 4) ? 0.5f : -0.5f});
    points = fallback;
    box = Aabb{};
    for (const Vec3f& p : points) box.extend(p);
  }
  up = normalize(up);
  const float ax = std::fabs(up.x), ay = std::fabs(up.y), az = std::fabs(up.z);
  // The side a viewer faces: −y for z-up scenes (terrain, CAD, our generated scenes), +z for
  // y-up ones (scans and game assets, which face +z).
  Vec3f front = az >= ax && az >= ay ? Vec3f{0, -1, 0} : Vec3f{0, 0, 1};
  front = normalize(front - up * dot(front, up));
  const Vec3f side = normalize(cross(up, front));
  const float azimuth = azimuth_degrees * kPi / 180.0f, elevation = elevation_degrees * kPi / 180.0f;
  const Vec3f dir = normalize(front * (std::cos(elevation) * std::cos(azimuth)) +
                              side * (std::cos(elevation) * std::sin(azimuth)) + up * std::sin(elevation));
  const Vec3f w = dir * -1.0f;
  const Vec3f r = normalize(cross(w, up)), u = cross(r, w);
  const float ty = std::tan(0.5f * fov_degrees * kPi / 180.0f), tx = ty * aspect;
  constexpr float margin = 0.92f;
  // The distance at which every point fits the picture, seen from `dir` around `target`;
  // then the target moved to centre the points' image, and the distance found again.
  Vec3f target = box.center();
  float d = 0;
  for (int pass = 0; pass < 3; ++pass) {
    d = 0;
    for (const Vec3f& p : points) {
      const Vec3f c = p - target;
      const float along = dot(c, dir);
      d = std::max({d, along + std::fabs(dot(c, r)) / (tx * margin), along + std::fabs(dot(c, u)) / (ty * margin)});
    }
    if (pass == 2) break;
    float lo_x = INFINITY, hi_x = -INFINITY, lo_y = INFINITY, hi_y = -INFINITY;
    for (const Vec3f& p : points) {
      const Vec3f c = p - target;
      const float z = d - dot(c, dir);
      if (!(z > 0)) continue;
      lo_x = std::min(lo_x, dot(c, r) / z), hi_x = std::max(hi_x, dot(c, r) / z);
      lo_y = std::min(lo_y, dot(c, u) / z), hi_y = std::max(hi_y, dot(c, u) / z);
    }
    if (!(hi_x >= lo_x && hi_y >= lo_y)) break;
    // Shift the view sideways by the offset of the image's centre, at the target's depth.
    target = target + r * (0.5f * (lo_x + hi_x) * d) + u * (0.5f * (lo_y + hi_y) * d);
  }
  Camera cam;
  cam.target = target;
  cam.eye = target + dir * d;
  cam.up = up;
  cam.fov_degrees = fov_degrees;
  return cam;
}

Projection::Projection(const Camera& c, int width, int height) : eye_(c.eye), width_(width), height_(height) {
  w_ = normalize(c.target - c.eye);
  r_ = normalize(cross(w_, c.up));
  u_ = cross(r_, w_);
  sy_ = std::tan(0.5f * c.fov_degrees * kPi / 180.0f);
  sx_ = sy_ * float(width) / float(height);
}

Ray Projection::primary(float x, float y) const {
  const float nx = (2.0f * x / float(width_) - 1.0f) * sx_;
  const float ny = (1.0f - 2.0f * y / float(height_)) * sy_;
  Ray r;
  r.origin = eye_;
  r.dir = w_ + r_ * nx + u_ * ny;
  return r;
}

Vec3f Projection::light() const { return normalize(w_ * -1.0f + u_ * 0.45f - r_ * 0.3f); }

float Projection::depth(Vec3f p) const { return dot(p - eye_, w_); }

void Projection::project(Vec3f p, float& x, float& y) const {
  const Vec3f q = p - eye_;
  const float z = dot(q, w_);
  x = (dot(q, r_) / (z * sx_) + 1.0f) * 0.5f * float(width_);
  y = (1.0f - dot(q, u_) / (z * sy_)) * 0.5f * float(height_);
}

Rgb8 map_colour(ColourMap map, float t) {
  if (std::isnan(t)) return kNanColour;
  t = clamp01(t);
  if (map == ColourMap::grey) {
    const auto g = std::uint8_t(std::lround(16.0f + 224.0f * t));
    return {g, g, g};
  }
  static constexpr Rgb8 kViridis[9] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},   {44, 113, 142}, {33, 144, 141},
                                       {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  const float x = t * 8.0f;
  const int i = std::min(7, int(x));
  const float f = x - float(i);
  const Rgb8 a = kViridis[i], b = kViridis[i + 1];
  const auto mix = [f](std::uint8_t p, std::uint8_t q) { return std::uint8_t(std::lround(float(p) + (float(q) - float(p)) * f)); };
  return {mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

int colour_bar_width(int width, int height) {
  const int bar_w = std::max(6, width / 64), margin = std::max(8, width / 40), scale = std::max(1, height / 200);
  const int labels = Canvas::text_width("-0.000", scale) + 2 * scale;  // the widest "%.3g" label, and its gap
  return margin + bar_w + 1 + labels + margin / 2;
}

Rgb8 background(int y, int height) {
  const float t = height > 1 ? float(y) / float(height - 1) : 0.0f;
  const auto mix = [t](float top, float bottom) { return std::uint8_t(std::lround(top + (bottom - top) * t)); };
  return {mix(78, 30), mix(84, 33), mix(96, 39)};
}

RenderResult render(const Tracer* tracer, const Mesh& mesh, const RenderOptions& opt) {
  check_image_size(opt.width, opt.height);
  check_camera(opt.camera);
  if (opt.aa < 1 || opt.aa > 8) throw InputError("--aa must be between 1 and 8, got " + std::to_string(opt.aa));
  if (!mesh.triangles.empty() && !tracer) throw std::invalid_argument("render: a mesh with triangles needs its tracer");
  if (!(opt.ao_distance > 0)) throw InputError("--ao-distance must be positive");
  if (opt.field) {
    const std::size_t want = opt.field->per_polygon ? mesh.polygon_count() : mesh.vertex_count();
    if (opt.field->values.size() != want)
      throw InputError("array " + opt.field->name + ": " + std::to_string(opt.field->values.size()) + " values for " +
                       std::to_string(want) + (opt.field->per_polygon ? " faces" : " points"));
    if (!(opt.field->hi > opt.field->lo)) throw InputError("array " + opt.field->name + ": empty colour range");
  }

  const Projection proj(opt.camera, opt.width, opt.height);
  SurfaceContext ctx{tracer, mesh, opt, proj, {}, {}, 0.0f, proj.light()};
  if (!mesh.triangles.empty()) {
    ctx.vertex_normals = vertex_normals(mesh, NormalSource::automatic);
    ctx.face_normals = triangle_normals(mesh);
    ctx.ray_offset = 1e-5f * bounds(mesh).diagonal();
  }

  Canvas canvas(opt.width, opt.height);
  std::vector<float> depth(std::size_t(opt.width) * std::size_t(opt.height), std::numeric_limits<float>::infinity());
  const int tiles_x = (opt.width + kTile - 1) / kTile, tiles_y = (opt.height + kTile - 1) / kTile;
  const std::uint64_t total = std::uint64_t(opt.width) * std::uint64_t(opt.height);
  std::atomic<std::uint64_t> done{0}, primary{0}, ao{0}, surface{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_x * tiles_y, 1), [&](const tbb::blocked_range<int>& range) {
    for (int t = range.begin(); t < range.end(); ++t) {
      const int tx = t % tiles_x, ty = t / tiles_x;
      TileStats s;
      if (mesh.triangles.empty()) {
        for (int y = ty * kTile; y < std::min(opt.height, (ty + 1) * kTile); ++y)
          for (int x = tx * kTile; x < std::min(opt.width, (tx + 1) * kTile); ++x)
            canvas.at(x, y) = to_float(background(y, opt.height));
      } else {
        s = render_tile(ctx, tx, ty, canvas, depth);
      }
      primary += s.primary;
      ao += s.ao;
      surface += s.surface;
      const std::uint64_t pixels = std::uint64_t(std::min(kTile, opt.width - tx * kTile)) *
                                   std::uint64_t(std::min(kTile, opt.height - ty * kTile));
      const std::uint64_t now = done += pixels;
      if (opt.progress) opt.progress(now, total);
    }
  });

  const float near = 1e-5f * std::max(1e-30f, length(opt.camera.target - opt.camera.eye));
  for (const Line& line : opt.lines) draw_line(canvas, depth, proj, line, near);
  for (const Marker& m : opt.markers) draw_marker(canvas, depth, proj, m, near);
  if (opt.field && opt.colour_bar) draw_colour_bar(canvas, *opt.field);

  RenderResult result;
  result.image = canvas.quantize();
  result.primary_rays = primary;
  result.ao_rays = ao;
  result.surface_pixels = surface;
  return result;
}

}  // namespace quadvis::render
