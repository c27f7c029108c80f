// quadvis render INPUT -o IMG.png: a picture of a mesh or of a result, ray traced through the
// quad-BVH (render.hpp), written as PNG.
//
// What INPUT may be, and what is drawn:
// - a mesh file (.obj .off .ply .stl .om): the surface, shaded by per-pixel AO and a head light;
// - a result .vtp with polygons (`ao`, `visibility`): the surface coloured by a point or cell
//   array (`--array`; by default AmbientOcclusion, else ViewCount), grey for AO, viridis else,
//   with a colour bar; `--array none` shades it like a mesh;
// - a result .vtp with lines (`los --pairs`): the sight lines, green where visible, red where
//   blocked (solid up to the first hit, marked with a dot, faint beyond), over the surface of
//   `--mesh MESH`, or else of the mesh the result records it was made from (field data `mesh`,
//   looked up as given and beside the .vtp), or alone when neither is found;
// - vertex cells of any .vtp (the `_viewpoints.vtp` of `visibility`, the points of `los --from
//   --to`) are drawn as dots. `--overlay FILE.vtp` (repeatable) adds the lines and points of
//   more files over the picture.
//
// Everything that can be refused is refused before a mesh is read or a tree built.
#include "command.hpp"
#include "common.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/png.hpp>
#include <quadvis/render.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace quadvis::cli {
namespace {

namespace fs = std::filesystem;

constexpr long long kMaxAoSamples = 4096;

struct RenderCliOptions {
  std::string input, output, mesh;
  std::string bvh;  ///< --bvh: the surface's quad-BVH from this .qbvh file instead of built
  std::vector<std::string> overlays;
  long long width = 1024, height = 768;  ///< signed, so that 0 and negatives get our message
  std::string camera = "auto";
  std::string up = "z";
  double fov = 40;
  double azimuth = 35, elevation = 25;  ///< of the auto camera, in degrees
  std::string array;  ///< "" (choose), "none", or a name
  std::string range;  ///< "" or "LO:HI"
  long long ao_samples = 16;
  std::optional<double> ao_distance;  ///< default: a fraction of the scene's diagonal
  long long aa = 2;
  std::uint64_t seed = 1;
  int threads = 0;
  bool json = false;
  bool quiet = false;
};

// ------------------------------------------------------------------------------ parsing

std::optional<double> parse_number(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = s.find(sep, start);
    parts.push_back(s.substr(start, at == std::string::npos ? std::string::npos : at - start));
    if (at == std::string::npos) return parts;
    start = at + 1;
  }
}

std::optional<Vec3f> parse_point(const std::string& s) {
  const auto parts = split(s, ',');
  if (parts.size() != 3) return std::nullopt;
  Vec3f p;
  for (int i = 0; i < 3; ++i) {
    const auto v = parse_number(parts[std::size_t(i)]);
    if (!v || !std::isfinite(float(*v))) return std::nullopt;
    p[i] = float(*v);
  }
  return p;
}

Vec3f parse_up(const std::string& s) {
  static const std::pair<const char*, Vec3f> kAxes[] = {
      {"x", {1, 0, 0}},  {"+x", {1, 0, 0}},  {"-x", {-1, 0, 0}}, {"y", {0, 1, 0}},  {"+y", {0, 1, 0}},
      {"-y", {0, -1, 0}}, {"z", {0, 0, 1}},  {"+z", {0, 0, 1}},  {"-z", {0, 0, -1}},
  };
  for (const auto& [name, axis] : kAxes)
    if (s == name) return axis;
  if (const auto p = parse_point(s); p && !(*p == Vec3f{})) return *p;
  throw InputError("--up must be an axis (x, y, z, -x, -y, -z) or a vector x,y,z, got '" + s + "'");
}

/// nullopt for "auto".
std::optional<render::Camera> parse_camera(const std::string& s, Vec3f up, float fov) {
  if (s == "auto") return std::nullopt;
  const auto parts = split(s, ':');
  std::optional<Vec3f> eye, target, cam_up = up;
  if (parts.size() == 2 || parts.size() == 3) {
    eye = parse_point(parts[0]);
    target = parse_point(parts[1]);
    if (parts.size() == 3) cam_up = parse_point(parts[2]);
  }
  if (!eye || !target || !cam_up)
    throw InputError("--camera must be auto or EYE:TARGET[:UP], each x,y,z (e.g. 3,-4,2:0,0,0:0,0,1), got '" + s + "'");
  render::Camera c;
  c.eye = *eye;
  c.target = *target;
  c.up = *cam_up;
  c.fov_degrees = fov;
  render::check_camera(c);
  return c;
}

std::pair<float, float> parse_range(const std::string& s) {
  const auto parts = split(s, ':');
  std::optional<double> lo, hi;
  if (parts.size() == 2) {
    lo = parse_number(parts[0]);
    hi = parse_number(parts[1]);
  }
  if (!lo || !hi) throw InputError("--range must be LO:HI (two numbers), got '" + s + "'");
  if (!(*hi > *lo)) throw InputError("--range: HI must be greater than LO, got '" + s + "'");
  return {float(*lo), float(*hi)};
}

// ------------------------------------------------------------------------------ inputs

/// What a file gives the picture: a surface (with the arrays that can colour it), lines, points.
struct Source {
  Mesh mesh;  ///< empty (no triangles) when the file has no polygons
  std::vector<io::DataArray> point_arrays, polygon_arrays;
  std::vector<render::Line> lines;
  std::vector<render::Marker> markers;
  std::string recorded_mesh;  ///< field data `mesh` of a result, "" when absent
  bool is_result = false;     ///< a .vtp (has arrays), not a mesh file
};

float value_at(const io::DataArray& a, std::size_t i) {
  return std::visit([i](const auto& v) { return float(v[i]); }, a.values);
}

const io::DataArray* find_array(const std::vector<io::DataArray>& arrays, const std::string& name, std::size_t tuples) {
  for (const io::DataArray& a : arrays)
    if (a.name == name && a.tuples() == tuples) return &a;
  return nullptr;
}

constexpr render::Rgb8 kVisibleColour{70, 205, 95}, kBlockedColour{235, 64, 52}, kLineColour{240, 200, 70};
constexpr render::Rgb8 kPointColour{235, 235, 245}, kObserverColour{90, 170, 255}, kTargetColour{255, 160, 60};

/// The lines and points of `data`, coloured by what they are.
void add_overlays(const io::PolyData& data, Source& out) {
  const std::size_t cells = data.verts.size() + data.lines.size() + data.polys.size();
  const io::DataArray* visible = find_array(data.cell_data, "Visible", cells);
  const io::DataArray* distance = find_array(data.cell_data, "HitDistance", cells);
  for (std::size_t k = 0; k < data.lines.size(); ++k) {
    const std::size_t cell = data.verts.size() + k;  // VTK numbers verts, then lines, then polys
    const std::uint32_t* idx = data.lines.indices.data() + data.lines.offsets[k];
    const std::size_t n = data.lines.offsets[k + 1] - data.lines.offsets[k];
    for (std::size_t j = 0; j + 1 < n; ++j) {
      const Vec3f a = data.points[idx[j]], b = data.points[idx[j + 1]];
      if (!visible) {
        out.lines.push_back({a, b, kLineColour});
        continue;
      }
      if (value_at(*visible, cell) != 0) {
        out.lines.push_back({a, b, kVisibleColour});
        continue;
      }
      // Blocked: solid up to the first hit, faint beyond it, a dot at the hit.
      const float len = length(b - a);
      const float d = distance && n == 2 ? value_at(*distance, cell) : std::numeric_limits<float>::quiet_NaN();
      if (std::isfinite(d) && len > 0 && d <= len) {
        const Vec3f hit = a + (b - a) * (d / len);
        out.lines.push_back({a, hit, kBlockedColour});
        out.lines.push_back({hit, b, kBlockedColour, 1.5f, 0.3f});
        out.markers.push_back({hit, kBlockedColour, 2.5f});
      } else {
        out.lines.push_back({a, b, kBlockedColour});
      }
    }
  }
  const io::DataArray* role = find_array(data.point_data, "Role", data.points.size());
  for (std::size_t k = 0; k < data.verts.size(); ++k)
    for (std::uint32_t j = data.verts.offsets[k]; j < data.verts.offsets[k + 1]; ++j) {
      const std::uint32_t p = data.verts.indices[j];
      render::Rgb8 colour = kPointColour;
      if (role) colour = value_at(*role, p) == 0 ? kObserverColour : kTargetColour;
      out.markers.push_back({data.points[p], colour, 4.0f});
    }
}

Source read_source(const std::string& path, bool with_surface) {
  Source s;
  if (extension_of(path) != ".vtp") {
    // Refused when its tree would not fit in memory or it is outside the scale the tracer handles.
    JobTrees trees;
    trees.writes_mesh = false;  // a picture is written, not the mesh
    s.mesh = read_traceable_mesh(path, trees);
    return s;
  }
  s.is_result = true;
  const io::PolyData data = io::read_vtp(path);
  for (const Vec3f& p : data.points)
    if (!is_finite(p)) throw InputError(path + ": has a point with non-finite coordinates");
  for (const io::FieldEntry& f : data.field_data)
    if (f.name == "mesh" && std::holds_alternative<std::string>(f.value)) s.recorded_mesh = std::get<std::string>(f.value);
  if (with_surface && data.polys.size() > 0) {
    s.mesh.positions = data.points;
    for (std::size_t k = 0; k < data.polys.size(); ++k) {
      const std::size_t n = data.polys.offsets[k + 1] - data.polys.offsets[k];
      if (n < 3) throw InputError(path + ": polygon " + std::to_string(k) + " has fewer than 3 points");
      s.mesh.add_polygon(data.polys.indices.data() + data.polys.offsets[k], n);
    }
    check_traceable_scale(path, s.mesh);  // a result's surface is traced like a mesh
    s.point_arrays = data.point_data;
    // Cell data of the polygons: cells are numbered verts, lines, polys.
    const std::size_t cells = data.verts.size() + data.lines.size() + data.polys.size();
    const std::size_t first = data.verts.size() + data.lines.size();
    for (const io::DataArray& a : data.cell_data) {
      if (a.tuples() != cells) continue;
      io::DataArray b{a.name, a.components, {}};
      std::visit(
          [&](const auto& v) {
            using V = std::decay_t<decltype(v)>;
            b.values = V(v.begin() + std::ptrdiff_t(first * std::size_t(a.components)), v.end());
          },
          a.values);
      s.polygon_arrays.push_back(std::move(b));
    }
  }
  add_overlays(data, s);
  return s;
}

std::string array_list(const Source& s) {
  std::string names;
  for (const auto* arrays : {&s.point_arrays, &s.polygon_arrays})
    for (const io::DataArray& a : *arrays) names += (names.empty() ? "" : ", ") + a.name;
  return names.empty() ? "none" : names;
}

/// The field --array names (or the default choice), nullopt for AO shading.
std::optional<render::ScalarField> choose_field(const RenderCliOptions& opt, const Source& s, const std::string& source_name) {
  if (opt.array == "none") return std::nullopt;
  if (!s.is_result) {
    if (opt.array.empty()) return std::nullopt;
    throw InputError(source_name + ": a mesh file has no arrays; --array colours a result .vtp (from quadvis ao or visibility)");
  }
  std::string name = opt.array;
  if (name.empty()) {
    for (const char* candidate : {"AmbientOcclusion", "ViewCount"})
      if (find_array(s.point_arrays, candidate, s.mesh.vertex_count()) ||
          find_array(s.polygon_arrays, candidate, s.mesh.polygon_count()))
        name = candidate;
    if (name.empty()) return std::nullopt;
  }
  render::ScalarField f;
  f.name = name;
  const io::DataArray* a = find_array(s.point_arrays, name, s.mesh.vertex_count());
  if (!a) {
    a = find_array(s.polygon_arrays, name, s.mesh.polygon_count());
    f.per_polygon = true;
  }
  if (!a) throw InputError(source_name + ": has no array '" + name + "' (its arrays: " + array_list(s) + ")");
  if (a->components != 1)
    throw InputError(source_name + ": array '" + name + "' has " + std::to_string(a->components) +
                     " components; --array takes a scalar array (one component)");
  f.values.resize(a->tuples());
  for (std::size_t i = 0; i < f.values.size(); ++i) f.values[i] = value_at(*a, i);
  if (name == "AmbientOcclusion") {
    f.map = render::ColourMap::grey;
    f.lo = 0;
    f.hi = 1;
  } else if (std::holds_alternative<std::vector<std::uint8_t>>(a->values)) {
    f.lo = 0;  // 0/1 masks (Visible_<k>)
    f.hi = 1;
  } else {
    f.lo = std::numeric_limits<float>::infinity();
    f.hi = -f.lo;
    for (const float v : f.values)
      if (std::isfinite(v)) {
        f.lo = std::min(f.lo, v);
        f.hi = std::max(f.hi, v);
      }
    if (!(f.hi >= f.lo)) f.lo = 0, f.hi = 1;  // no finite value
    if (f.hi == f.lo) f.hi = f.lo + 1;
  }
  if (!opt.range.empty()) std::tie(f.lo, f.hi) = parse_range(opt.range);
  return f;
}

/// The mesh a lines-only result was made from: as recorded, or beside the result.
std::optional<fs::path> find_recorded_mesh(const std::string& recorded, const fs::path& input) {
  if (recorded.empty()) return std::nullopt;
  std::error_code ec;
  const fs::path p(recorded);
  if (fs::is_regular_file(p, ec)) return p;
  if (p.is_relative() && fs::is_regular_file(input.parent_path() / p, ec)) return input.parent_path() / p;
  if (fs::is_regular_file(input.parent_path() / p.filename(), ec)) return input.parent_path() / p.filename();
  return std::nullopt;
}

void check_options(const RenderCliOptions& opt) {
  render::check_image_size(opt.width, opt.height);
  if (extension_of(opt.output) != ".png")
    throw InputError(opt.output + ": render writes PNG; give -o a .png name");
  if (opt.ao_samples < 0) throw InputError("--ao-samples must be at least 0, got " + std::to_string(opt.ao_samples));
  if (opt.ao_samples > kMaxAoSamples)
    throw InputError("--ao-samples must be at most " + std::to_string(kMaxAoSamples) + ", got " + std::to_string(opt.ao_samples));
  if (opt.aa < 1 || opt.aa > 8) throw InputError("--aa must be between 1 and 8, got " + std::to_string(opt.aa));
  if (!(opt.fov >= 1 && opt.fov <= 170)) throw InputError(fmt::format("--fov must be between 1 and 170 degrees, got {}", opt.fov));
  if (opt.ao_distance && !(*opt.ao_distance > 0 && float(*opt.ao_distance) > 0))
    throw InputError(fmt::format("--ao-distance must be positive, got {}", *opt.ao_distance));
  if (!opt.range.empty()) parse_range(opt.range);
  if (!std::isfinite(opt.azimuth)) throw InputError("--azimuth must be a finite number of degrees");
  if (!(opt.elevation > -90 && opt.elevation < 90))
    throw InputError(fmt::format("--elevation must be between -90 and 90 degrees (exclusive), got {}", opt.elevation));
}

nlohmann::json to_json(Vec3f v) { return {v.x, v.y, v.z}; }

int run_render(const RenderCliOptions& opt) {
  check_options(opt);
  const Vec3f up = parse_up(opt.up);
  const std::optional<render::Camera> fixed_camera = parse_camera(opt.camera, up, float(opt.fov));
  std::vector<fs::path> inputs{opt.input};
  if (!opt.mesh.empty()) inputs.push_back(opt.mesh);
  if (!opt.bvh.empty()) inputs.push_back(opt.bvh);
  for (const std::string& o : opt.overlays) inputs.push_back(o);
  const fs::path output(opt.output);
  io::check_output_paths({&output, 1}, inputs);
  for (const std::string& o : opt.overlays)
    if (extension_of(o) != ".vtp") throw InputError(o + ": --overlay takes a .vtp file (lines and points are drawn)");

  const ThreadLimit limit(opt.threads);
  precheck_bvh_file(opt.bvh);
  const auto load_start = std::chrono::steady_clock::now();
  Source input = read_source(opt.input, true);
  const bool input_has_surface = !input.mesh.triangles.empty();
  if (!opt.mesh.empty() && input_has_surface)
    throw InputError("--mesh is for results without a surface of their own (line of sight); " + opt.input +
                     " has polygons");
  // The surface: the input's own, or for a lines/points-only result --mesh or the recorded mesh.
  std::string surface_name = opt.input;
  Source surface;
  if (input_has_surface) {
    surface = std::move(input);
    input = Source{};
    input.lines = std::move(surface.lines);
    input.markers = std::move(surface.markers);
    surface.lines.clear();
    surface.markers.clear();
  } else {
    std::optional<fs::path> mesh_path;
    if (!opt.mesh.empty()) {
      mesh_path = opt.mesh;
    } else if (input.is_result) {
      mesh_path = find_recorded_mesh(input.recorded_mesh, opt.input);
      if (!mesh_path && !input.recorded_mesh.empty() && !opt.quiet && !opt.json)
        fmt::print(stderr, "quadvis: note: {} was made from {}, which is not found; drawing it alone (give --mesh)\n",
                   opt.input, input.recorded_mesh);
    }
    if (mesh_path) {
      surface_name = mesh_path->string();
      surface = read_source(surface_name, true);
      if (surface.mesh.triangles.empty()) throw InputError(surface_name + ": has no polygons to draw the lines over");
    }
  }
  for (const std::string& o : opt.overlays) {
    Source extra = read_source(o, false);
    input.lines.insert(input.lines.end(), extra.lines.begin(), extra.lines.end());
    input.markers.insert(input.markers.end(), extra.markers.begin(), extra.markers.end());
  }
  if (surface.mesh.triangles.empty() && input.lines.empty() && input.markers.empty())
    throw InputError(opt.input + ": nothing to draw (no polygons, lines or points)");
  if (!input_has_surface && !opt.array.empty() && opt.array != "none" && surface.mesh.triangles.empty())
    throw InputError(opt.input + ": has no surface to colour by --array " + opt.array + " (give --mesh)");
  const std::optional<render::ScalarField> field = choose_field(opt, surface, surface_name);
  if (!field && !opt.range.empty())
    throw InputError("--range sets the colour map of an array; " + opt.input + " is shaded by AO (no --array)");
  const double load_seconds = seconds_since(load_start);

  const auto build_start = std::chrono::steady_clock::now();
  std::unique_ptr<Qbvh> bvh;
  if (!opt.bvh.empty() && surface.mesh.triangles.empty())
    throw InputError("--bvh " + opt.bvh + ": " + opt.input + " has no surface to trace (the tree is of a surface)");
  if (!opt.bvh.empty())
    bvh = load_qbvh(surface.mesh, opt.bvh);
  else if (!surface.mesh.triangles.empty())
    bvh = Qbvh::build(surface.mesh);
  release_build_memory();
  const double build_seconds = opt.bvh.empty() ? seconds_since(build_start) : 0.0;
  const double bvh_load_seconds = opt.bvh.empty() ? 0.0 : seconds_since(build_start);

  // What the auto camera frames: the vertices the surface uses, every line end and point.
  std::vector<Vec3f> drawn;
  std::vector<bool> used(surface.mesh.vertex_count(), false);
  for (const Triangle& t : surface.mesh.triangles)
    for (const std::uint32_t v : t) used[v] = true;
  for (std::size_t v = 0; v < used.size(); ++v)
    if (used[v]) drawn.push_back(surface.mesh.positions[v]);
  for (const render::Line& l : input.lines) drawn.insert(drawn.end(), {l.from, l.to});
  for (const render::Marker& m : input.markers) drawn.push_back(m.at);
  Aabb box;
  for (const Vec3f& p : drawn) box.extend(p);
  render::RenderOptions ro;
  ro.width = int(opt.width);
  ro.height = int(opt.height);
  if (fixed_camera) {
    ro.camera = *fixed_camera;
  } else {
    // Framed in the part of the picture the colour bar leaves free, when there is one.
    const int reserve = field && opt.width > 200 ? render::colour_bar_width(ro.width, ro.height) : 0;
    ro.camera = render::auto_camera(drawn, up, float(opt.fov), float(ro.width - reserve) / float(ro.height),
                                    float(opt.azimuth), float(opt.elevation));
    // Then moved sideways by half the reserve, so that region is centred in the whole picture.
    const Vec3f w = normalize(ro.camera.target - ro.camera.eye), r = normalize(cross(w, ro.camera.up));
    const float half_width = std::tan(0.5f * ro.camera.fov_degrees * 3.14159265f / 180.0f) * float(ro.width) / float(ro.height);
    const float shift = float(reserve) / float(ro.width) * half_width * length(ro.camera.target - ro.camera.eye);
    ro.camera.eye = ro.camera.eye + r * shift;
    ro.camera.target = ro.camera.target + r * shift;
  }
  ro.ao_samples = unsigned(opt.ao_samples);
  const float diagonal = box.diagonal() > 0 ? box.diagonal() : 1.0f;
  ro.ao_distance = opt.ao_distance ? float(*opt.ao_distance) : 0.2f * diagonal;
  ro.aa = unsigned(opt.aa);
  ro.seed = opt.seed;
  ro.field = field ? &*field : nullptr;
  // Lines and dots scale with the picture: 1.5 px and 4 px at 1024 wide.
  const float scale = std::max(1.0f, float(std::min(opt.width, opt.height)) / 768.0f);
  ro.lines = std::move(input.lines);
  for (render::Line& l : ro.lines) l.width *= scale;
  ro.markers = std::move(input.markers);
  for (render::Marker& m : ro.markers) m.radius *= scale;

  Progress progress("render", opt.quiet || opt.json);
  if (progress.enabled()) ro.progress = [&progress](std::uint64_t done, std::uint64_t total) { progress.update(done, total); };
  const auto render_start = std::chrono::steady_clock::now();
  const render::RenderResult result = render::render(bvh.get(), surface.mesh, ro);
  const double render_seconds = seconds_since(render_start);
  progress.finish();
  io::write_png(output, result.image);

  const std::uint64_t rays = result.primary_rays + result.ao_rays;
  const double mrays = render_seconds > 0 ? double(rays) / render_seconds * 1e-6 : 0.0;
  const std::string shading = field ? "array " + field->name : fmt::format("AO {} samples", ro.ao_samples);
  if (opt.json) {
    nlohmann::json j{
        {"input", opt.input},
        {"output", opt.output},
        {"surface", surface.mesh.triangles.empty() ? nlohmann::json(nullptr) : nlohmann::json(surface_name)},
        {"width", ro.width},
        {"height", ro.height},
        {"camera",
         {{"eye", to_json(ro.camera.eye)}, {"target", to_json(ro.camera.target)}, {"up", to_json(ro.camera.up)},
          {"fov", ro.camera.fov_degrees}, {"auto", !fixed_camera}}},
        {"array", field ? nlohmann::json(field->name) : nlohmann::json(nullptr)},
        {"range", field ? nlohmann::json{field->lo, field->hi} : nlohmann::json(nullptr)},
        {"colour_map", field ? (field->map == render::ColourMap::grey ? "grey" : "viridis") : "ao"},
        {"ao_samples", field ? 0u : ro.ao_samples},
        {"ao_distance", ro.ao_distance},
        {"aa", ro.aa},
        {"seed", ro.seed},
        {"lines", ro.lines.size()},
        {"points", ro.markers.size()},
        {"threads", limit.threads()},
        {"primary_rays", result.primary_rays},
        {"ao_rays", result.ao_rays},
        {"surface_pixels", result.surface_pixels},
        {"load_seconds", load_seconds},
        {"build_seconds", build_seconds},
        {"bvh_file", opt.bvh.empty() ? nlohmann::json(nullptr) : nlohmann::json(opt.bvh)},
        {"bvh_load_seconds", bvh_load_seconds},
        {"render_seconds", render_seconds},
        {"mrays_per_second", mrays},
    };
    fmt::print("{}\n", j.dump(2));
  } else if (!opt.quiet) {
    fmt::print("{}: {} x {}, {}, {} rays in {:.3f} s ({:.2f} Mrays/s, {} threads; tree {} in {:.3f} s)\n", opt.input,
               ro.width, ro.height, shading, rays, render_seconds, mrays, limit.threads(),
               opt.bvh.empty() ? "built" : "loaded from " + opt.bvh, opt.bvh.empty() ? build_seconds : bvh_load_seconds);
    fmt::print("written to {}\n", opt.output);
  }
  return 0;
}

}  // namespace

void add_render(CLI::App& app, Runner& run) {
  auto opt = std::make_shared<RenderCliOptions>();
  CLI::App* cmd = app.add_subcommand("render", "ray trace a PNG picture of a mesh or of a result .vtp");
  cmd->add_option("INPUT", opt->input, "a mesh (.obj .off .ply .stl .om) or a result .vtp of ao, los or visibility")
      ->required();
  cmd->add_option("-o,--output", opt->output, "output .png")->required();
  cmd->add_option("--width", opt->width, "image width in pixels")->capture_default_str();
  cmd->add_option("--height", opt->height, "image height in pixels")->capture_default_str();
  cmd->add_option("--camera", opt->camera, "auto (three-quarter view of everything drawn) or EYE:TARGET[:UP], each x,y,z")
      ->capture_default_str();
  cmd->add_option("--up", opt->up, "the world's up axis for the auto camera (x, y, z, -x, -y, -z or x,y,z)")
      ->capture_default_str();
  cmd->add_option("--azimuth", opt->azimuth, "auto camera: degrees around the up axis from the front (-y for z up, +z else)")
      ->capture_default_str();
  cmd->add_option("--elevation", opt->elevation, "auto camera: degrees above the horizon")->capture_default_str();
  cmd->add_option("--fov", opt->fov, "vertical field of view in degrees")->capture_default_str();
  cmd->add_option("--array", opt->array,
                  "colour a result by this point or cell array (default: AmbientOcclusion, else ViewCount; none: AO shading)");
  cmd->add_option("--range", opt->range, "LO:HI: the values at the ends of the colour map (default: the array's range; 0:1 for AO)");
  cmd->add_option("--ao-samples", opt->ao_samples, "AO rays a pixel when shading a plain surface (0: head light only)")
      ->capture_default_str();
  cmd->add_option("--ao-distance", opt->ao_distance, "AO rays reach this far (default: 0.2 x the scene's diagonal; inf: unlimited)");
  cmd->add_option("--aa", opt->aa, "N x N primary rays a pixel (antialiasing)")->capture_default_str();
  cmd->add_option("--mesh", opt->mesh, "the surface to draw a line-of-sight result over (default: the mesh it records)");
  cmd->add_option("--bvh", opt->bvh,
                  "the surface's quad-BVH from this .qbvh file (quadvis build) instead of building it");
  cmd->add_option("--overlay", opt->overlays, "also draw the lines and points of this .vtp (repeatable)");
  cmd->add_option("--seed", opt->seed, "seed of the per-pixel sample rotation")->capture_default_str();
  add_threads_option(*cmd, opt->threads);
  cmd->add_flag("--json", opt->json, "print one JSON object instead of text");
  cmd->add_flag("--quiet", opt->quiet, "no progress bar, no summary");
  cmd->callback([opt, &run] { run = [opt] { return run_render(*opt); }; });
}

}  // namespace quadvis::cli
