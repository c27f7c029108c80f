// `quadvis ao` end to end: the real binary on shipped scenes with known answers, each output
// format read back, byte-identical results for any thread count, and every bad input refused
// with exit status 2, a message and no file.
//
// Statistical tolerances: an AO estimate from N cosine-weighted directions is the open fraction
// of N Bernoulli trials of the true value p, so its standard deviation is at most
// sqrt(p(1-p)/N) for independent directions (the stratified Hammersley set only lowers it);
// tests allow 4 of those (a false failure about once in 16 000 runs) plus the scene's stated
// model error.
#include "support/run.hpp"

#include <quadvis/io.hpp>
#include <quadvis/version.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

namespace quadvis::test {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) { return read_file(p); }

/// A CSV as `ao` writes it: the header line, and each row's numbers (floats, as written).
struct Csv {
  std::string header;
  std::vector<std::vector<float>> rows;
};

Csv read_csv(const fs::path& p) {
  Csv csv;
  std::istringstream in(slurp(p));
  std::getline(in, csv.header);
  for (std::string line; std::getline(in, line);) {
    std::vector<float> row;
    std::istringstream cells(line);
    for (std::string cell; std::getline(cells, cell, ',');) {
      char* end = nullptr;
      row.push_back(std::strtof(cell.c_str(), &end));
      EXPECT_EQ(*end, '\0') << "not a number: " << cell;
    }
    csv.rows.push_back(std::move(row));
  }
  return csv;
}

/// The number after "key": in a JSON text (the tests cannot link a JSON parser, see the report).
std::optional<double> json_number(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": (-?[0-9][0-9.eE+-]*)"))) return std::nullopt;
  return std::strtod(m[1].str().c_str(), nullptr);
}

double sigma(double p, unsigned n) { return std::sqrt(p * (1 - p) / n); }

const io::DataArray* find_array(const std::vector<io::DataArray>& arrays, const std::string& name) {
  for (const io::DataArray& a : arrays)
    if (a.name == name) return &a;
  return nullptr;
}

const io::FieldEntry* find_field(const io::PolyData& d, const std::string& name) {
  for (const io::FieldEntry& f : d.field_data)
    if (f.name == name) return &f;
  return nullptr;
}

/// Runs `quadvis ao` and expects success with nothing on stderr (no progress bar off a terminal).
RunResult run_ok(const std::vector<std::string>& args) {
  std::vector<std::string> all{"ao"};
  all.insert(all.end(), args.begin(), args.end());
  RunResult r = run_quadvis(all);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  return r;
}

// ------------------------------------------------------------------------------------ answers

TEST(CliAo, EveryVertexOfTheClosedConvexIcosphereHasAoExactlyOne) {
  TempDir dir;
  const RunResult r = run_ok({data_file("icosphere.off"), "-o", dir / "ico.csv", "--samples", "64", "--quiet"});
  EXPECT_EQ(r.out, "");  // --quiet: no summary
  const Csv csv = read_csv(dir / "ico.csv");
  EXPECT_EQ(csv.header, "id,ao");
  ASSERT_EQ(csv.rows.size(), 2562u);
  for (std::size_t v = 0; v < csv.rows.size(); ++v) {
    ASSERT_EQ(csv.rows[v].size(), 2u);
    ASSERT_EQ(csv.rows[v][0], float(v));
    ASSERT_EQ(csv.rows[v][1], 1.0f) << "vertex " << v;
  }
}

TEST(CliAo, EveryFaceOfTheIcosphereHasAoExactlyOnePerFace) {
  TempDir dir;
  run_ok({data_file("icosphere.off"), "-o", dir / "faces.csv", "--samples", "32", "--per-face", "--quiet"});
  const Csv csv = read_csv(dir / "faces.csv");
  ASSERT_EQ(csv.rows.size(), 5120u);  // one row per face
  for (std::size_t f = 0; f < csv.rows.size(); ++f) ASSERT_EQ(csv.rows[f][1], 1.0f) << "face " << f;
}

TEST(CliAo, BottomOfTheWellSeesTheSkyByTheViewFactorOfItsPolygonalMouth) {
  // data/README.md: well(1, 1, 64), vertex 0 = bottom centre, normal +z: r²/(r²+h²) = 0.5 for a
  // round mouth, 0.499598 for the 64-gon (scenes.hpp), known to the 6 digits given.
  const unsigned samples = 4096;  // 1473 vertices x 4096 = 6 M rays: a few seconds
  TempDir dir;
  run_ok({data_file("well_r1_h1.off"), "-o", dir / "well.csv", "--samples", std::to_string(samples), "--quiet"});
  const Csv csv = read_csv(dir / "well.csv");
  ASSERT_EQ(csv.rows.size(), 1473u);
  const double expected = 0.499598;
  EXPECT_NEAR(csv.rows[0][1], expected, 4 * sigma(expected, samples) + 1e-6);
}

TEST(CliAo, AMaxDistanceShorterThanTheWallsNearestPointLetsTheBottomCentreSeeEverything) {
  // From the bottom centre every wall point is at least the apothem cos(π/64) ≈ 0.9988 away:
  // rays of length 0.9 hit nothing, whatever the samples (exact); unlimited ones see ~0.5.
  TempDir dir;
  const RunResult near = run_ok(
      {data_file("well_r1_h1.off"), "-o", dir / "near.csv", "--samples", "64", "--max-distance", "0.9", "--json"});
  EXPECT_EQ(read_csv(dir / "near.csv").rows.at(0).at(1), 1.0f);
  EXPECT_EQ(json_number(near.out, "max_distance"), 0.9);  // as given, not as the float the rays use
  run_ok({data_file("well_r1_h1.off"), "-o", dir / "far.csv", "--samples", "64", "--quiet"});
  EXPECT_LT(read_csv(dir / "far.csv").rows.at(0).at(1), 0.75f);
}

// ------------------------------------------------------------------------------------ formats

TEST(CliAo, VtpHasAoNormalsAndUnitBentNormalsPerVertexAndTheOptionsAsFieldData) {
  TempDir dir;
  const auto out = dir / "wall.vtp";
  run_ok({data_file("floor_with_wall.off"), "-o", out, "--samples", "128", "--seed", "7", "--bent-normals", "--quiet"});
  const io::PolyData d = io::read_vtp(out);
  ASSERT_EQ(d.points.size(), 833u);
  EXPECT_EQ(d.polys.size(), 768u);  // the original quads, not the tracing triangles
  EXPECT_TRUE(d.cell_data.empty());

  const io::DataArray* ao = find_array(d.point_data, "AmbientOcclusion");
  ASSERT_NE(ao, nullptr);
  ASSERT_TRUE(std::holds_alternative<std::vector<float>>(ao->values));
  EXPECT_EQ(ao->components, 1);
  ASSERT_EQ(ao->tuples(), 833u);
  double sum = 0;
  for (const float a : std::get<std::vector<float>>(ao->values)) {
    ASSERT_GE(a, 0.0f);
    ASSERT_LE(a, 1.0f);
    sum += a;
  }
  EXPECT_LT(sum / 833, 0.95);  // the wall shades the floor: not everything is open

  const io::DataArray* normals = find_array(d.point_data, "Normals");
  ASSERT_NE(normals, nullptr);
  EXPECT_EQ(normals->components, 3);
  EXPECT_EQ(normals->tuples(), 833u);

  const io::DataArray* bent = find_array(d.point_data, "BentNormal");
  ASSERT_NE(bent, nullptr);
  ASSERT_EQ(bent->components, 3);
  ASSERT_EQ(bent->tuples(), 833u);
  const auto& b = std::get<std::vector<float>>(bent->values);
  for (std::size_t v = 0; v < 833; ++v)
    ASSERT_NEAR(std::hypot(b[3 * v], b[3 * v + 1], b[3 * v + 2]), 1.0, 1e-5) << "vertex " << v;

  const io::FieldEntry* samples = find_field(d, "samples");
  ASSERT_NE(samples, nullptr);
  EXPECT_EQ(std::get<double>(samples->value), 128.0);
  const io::FieldEntry* seed = find_field(d, "seed");
  ASSERT_NE(seed, nullptr);
  EXPECT_EQ(std::get<std::string>(seed->value), "7");
  const io::FieldEntry* distance = find_field(d, "max_distance");
  ASSERT_NE(distance, nullptr);
  EXPECT_TRUE(std::isinf(std::get<double>(distance->value)));
  const io::FieldEntry* mode = find_field(d, "normals");
  ASSERT_NE(mode, nullptr);
  EXPECT_EQ(std::get<std::string>(mode->value), "area");
  const io::FieldEntry* version = find_field(d, "quadvis_version");
  ASSERT_NE(version, nullptr);
  EXPECT_EQ(std::get<std::string>(version->value), kVersion);
  const io::FieldEntry* per_face = find_field(d, "per_face");
  ASSERT_NE(per_face, nullptr);
  EXPECT_EQ(std::get<double>(per_face->value), 0.0);
}

TEST(CliAo, VtpPerFacePutsTheArraysInCellDataOnePerPolygon) {
  TempDir dir;
  const auto out = dir / "box.vtp";
  run_ok({data_file("open_box.off"), "-o", out, "--samples", "32", "--per-face", "--bent-normals",
          "--max-distance", "0.5", "--quiet"});
  const io::PolyData d = io::read_vtp(out);
  ASSERT_EQ(d.polys.size(), 1280u);  // quads: 2560 triangles, 1280 polygons
  EXPECT_TRUE(d.point_data.empty());
  for (const char* name : {"AmbientOcclusion", "Normals", "BentNormal"}) {
    const io::DataArray* a = find_array(d.cell_data, name);
    ASSERT_NE(a, nullptr) << name;
    EXPECT_EQ(a->tuples(), 1280u) << name;
  }
  const auto& ao = std::get<std::vector<float>>(find_array(d.cell_data, "AmbientOcclusion")->values);
  for (const float a : ao) ASSERT_TRUE(a >= 0.0f && a <= 1.0f) << a;
  EXPECT_EQ(std::get<double>(find_field(d, "per_face")->value), 1.0);
  EXPECT_EQ(std::get<double>(find_field(d, "max_distance")->value), 0.5);
  EXPECT_EQ(std::get<std::string>(find_field(d, "normals")->value), "face");
}

TEST(CliAo, PlyKeepsTheMeshAndCarriesTheSameAoAsTheCsvAsFloatPropertyAndGreyColour) {
  TempDir dir;
  const std::vector<std::string> common{data_file("open_box.off"), "--samples", "64", "--quiet"};
  std::vector<std::string> ply = common, csv = common;
  ply.insert(ply.end(), {"-o", dir / "box.ply"});
  csv.insert(csv.end(), {"-o", dir / "box.csv"});
  run_ok(ply);
  run_ok(csv);
  const Mesh in = io::read_mesh(data_file("open_box.off"));
  const Mesh back = io::read_mesh(dir / "box.ply");
  EXPECT_EQ(back.vertex_count(), in.vertex_count());
  EXPECT_EQ(back.polygon_count(), in.polygon_count());
  EXPECT_EQ(back.positions, in.positions);
  EXPECT_EQ(back.polygon_indices, in.polygon_indices);

  const std::string bytes = slurp(dir / "box.ply");
  const std::string end = "end_header\n";
  const std::size_t header_size = bytes.find(end) + end.size();
  const std::string header = bytes.substr(0, header_size);
  EXPECT_NE(header.find("format binary_little_endian 1.0\n"), std::string::npos) << header;
  const std::string vertex_properties =
      "element vertex 1313\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
      "property uchar green\nproperty uchar blue\nproperty float ambient_occlusion\nelement face";
  ASSERT_NE(header.find(vertex_properties), std::string::npos) << header;
  // Records of x y z (float) r g b (uchar) ao (float), little endian like this machine.
  const Csv values = read_csv(dir / "box.csv");
  ASSERT_EQ(values.rows.size(), 1313u);
  ASSERT_GE(bytes.size(), header_size + 1313 * 19);
  bool some_shade = false;
  for (std::size_t v = 0; v < 1313; ++v) {
    const char* record = bytes.data() + header_size + v * 19;
    float ao = 0;
    std::memcpy(&ao, record + 15, 4);
    ASSERT_EQ(ao, values.rows[v][1]) << "vertex " << v;
    const auto grey = static_cast<unsigned char>(record[12]);
    ASSERT_LE(std::fabs(grey - 255.0 * ao), 0.5 + 1e-3) << "vertex " << v;
    some_shade = some_shade || grey < 200;
  }
  EXPECT_TRUE(some_shade);  // inside an open box, the floor is in shade
}

TEST(CliAo, ThreeTrianglesOnOneEdgeAllSurviveAnObjAndOffRoundTrip) {
  // Edge 1–2 is in three triangles: OpenMesh's halfedge mesh would drop the third.
  TempDir dir;
  const auto in = dir.write("fin.obj",
                            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0.5 1\n"
                            "f 1 2 3\nf 2 4 3\nf 2 3 5\n");
  const Mesh original = io::read_mesh(in);
  ASSERT_EQ(original.polygon_count(), 3u);
  for (const char* name : {"fin_ao.obj", "fin_ao.off"}) {
    run_ok({in, "-o", dir / name, "--samples", "16", "--quiet"});
    const Mesh back = io::read_mesh(dir / name);
    EXPECT_EQ(back.positions, original.positions) << name;
    EXPECT_EQ(back.polygon_offsets, original.polygon_offsets) << name;
    EXPECT_EQ(back.polygon_indices, original.polygon_indices) << name;
  }
  // The OBJ carries AO as a colour after each position: 6 numbers on every "v" line.
  std::istringstream obj(slurp(dir / "fin_ao.obj"));
  int coloured = 0;
  for (std::string line; std::getline(obj, line);) {
    std::istringstream tokens(line);
    std::string key, t;
    tokens >> key;
    int n = 0;
    while (tokens >> t) ++n;
    if (key == "v") coloured += n == 6;
  }
  EXPECT_EQ(coloured, 5);
  EXPECT_EQ(slurp(dir / "fin_ao.off").rfind("COFF\n", 0), 0u);
}

TEST(CliAo, CsvWithBentNormalsHasFiveColumnsAndUnitBentNormals) {
  TempDir dir;
  run_ok({data_file("floor_with_wall.off"), "-o", dir / "b.csv", "--samples", "64", "--bent-normals", "--quiet"});
  const Csv csv = read_csv(dir / "b.csv");
  EXPECT_EQ(csv.header, "id,ao,bent_x,bent_y,bent_z");
  ASSERT_EQ(csv.rows.size(), 833u);
  for (const auto& row : csv.rows) {
    ASSERT_EQ(row.size(), 5u);
    ASSERT_NEAR(std::hypot(row[2], row[3], row[4]), 1.0, 1e-5);
  }
}

TEST(CliAo, NormalsOptionChoosesTheFilesOrTheComputedNormalsAndSaysWhich) {
  // A flat square whose file normals lean towards +y: --normals file casts around those,
  // --normals angle around the plane's own +z.
  TempDir dir;
  const auto in = dir.write("tilted.off",
                            "NOFF\n4 1 0\n0 0 0 0 0.6 0.8\n1 0 0 0 0.6 0.8\n1 1 0 0 0.6 0.8\n0 1 0 0 0.6 0.8\n"
                            "4 0 1 2 3\n");
  for (const auto& [mode, want] : {std::pair{"file", Vec3f{0, 0.6f, 0.8f}}, {"angle", Vec3f{0, 0, 1}}}) {
    const auto out = dir / (std::string(mode) + ".vtp");
    run_ok({in, "-o", out, "--samples", "8", "--normals", mode, "--quiet"});
    const io::PolyData d = io::read_vtp(out);
    EXPECT_EQ(std::get<std::string>(find_field(d, "normals")->value), mode);
    const io::DataArray* normals = find_array(d.point_data, "Normals");
    ASSERT_NE(normals, nullptr);
    const auto& n = std::get<std::vector<float>>(normals->values);
    ASSERT_EQ(n.size(), 12u);
    for (std::size_t v = 0; v < 4; ++v)
      EXPECT_EQ((Vec3f{n[3 * v], n[3 * v + 1], n[3 * v + 2]}), normalize(want)) << mode << " vertex " << v;
    // Nothing but the square itself, which no ray hits: open whichever way the normals lean.
    for (const float a : std::get<std::vector<float>>(find_array(d.point_data, "AmbientOcclusion")->values))
      EXPECT_EQ(a, 1.0f) << mode;
  }
}

// -------------------------------------------------------------------------------- determinism

TEST(CliAo, OutputBytesAreTheSameForOneAndTwoThreadsAndOnRerun) {
  TempDir dir;
  for (const char* ext : {".vtp", ".csv"}) {
    std::vector<std::string> files;
    for (const char* threads : {"1", "2", "2"}) {
      const std::string out = (dir / (std::string("t") + threads + "_" + std::to_string(files.size()) + ext)).string();
      run_ok({data_file("floor_with_wall.off"), "-o", out, "--samples", "64", "--bent-normals", "--threads", threads,
              "--seed", "3", "--quiet"});
      files.push_back(slurp(out));
    }
    ASSERT_FALSE(files[0].empty()) << ext;
    EXPECT_EQ(files[0], files[1]) << ext << ": 1 thread vs 2";
    EXPECT_EQ(files[1], files[2]) << ext << ": rerun";
  }
  // Another seed rotates the sample sets: some estimate changes (so the seed is used).
  run_ok({data_file("floor_with_wall.off"), "-o", dir / "seed4.csv", "--samples", "64", "--bent-normals", "--seed", "4",
          "--quiet"});
  EXPECT_NE(slurp(dir / "seed4.csv"), slurp(dir / "t1_0.csv"));
}

// ---------------------------------------------------------------------------------- summaries

TEST(CliAo, JsonSummaryCountsPointsAndRaysAndGivesTheMeanAo) {
  TempDir dir;
  const auto out = dir / "ico.vtp";
  const RunResult r = run_ok({data_file("icosphere.off"), "-o", out, "--samples", "64", "--seed", "5", "--json"});
  const std::string& j = r.out;
  ASSERT_FALSE(j.empty());
  EXPECT_EQ(j.front(), '{');
  EXPECT_EQ(json_number(j, "vertices"), 2562.0);
  EXPECT_EQ(json_number(j, "points"), 2562.0);
  EXPECT_EQ(json_number(j, "rays"), 2562.0 * 64);
  EXPECT_EQ(json_number(j, "samples"), 64.0);
  EXPECT_EQ(json_number(j, "seed"), 5.0);
  EXPECT_EQ(json_number(j, "mean_ao"), 1.0);
  for (const char* key : {"build_seconds", "trace_seconds", "mrays_per_second"}) {
    const std::optional<double> x = json_number(j, key);
    ASSERT_TRUE(x.has_value()) << key << " missing in " << j;
    EXPECT_GT(*x, 0.0) << key;
  }
  EXPECT_NE(j.find("\"output\": \"" + out.string() + "\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"max_distance\": null"), std::string::npos) << j;  // unlimited
  EXPECT_TRUE(fs::exists(out));
}

TEST(CliAo, WithoutJsonOrQuietAShortSummaryNamesTheOutputAndTheMeanAo) {
  TempDir dir;
  const auto out = dir / "ico.csv";
  const RunResult r = run_ok({data_file("icosphere.off"), "-o", out, "--samples", "16"});
  EXPECT_NE(r.out.find("2562 vertices x 16 samples = 40992 rays"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("mean AO 1.0000, written to " + out.string()), std::string::npos) << r.out;
}

// --------------------------------------------------------------------------------- bad input

struct BadCase {
  std::string what;
  std::vector<std::string> args;  ///< after "ao"; "@" is replaced by the temp folder
  std::string message;            ///< expected in stderr
};

TEST(CliAo, BadInputExitsWithStatusTwoAndAMessageAndWritesNothing) {
  const std::string ico = data_file("icosphere.off").string();
  const std::vector<BadCase> cases{
      {"missing mesh", {"@/nothing.off", "-o", "@/out.vtp"}, "nothing.off: no such file"},
      {"unknown extension", {ico, "-o", "@/out.xyz"}, "out.xyz: unknown output extension '.xyz' (expected .vtp .pvtp .ply .obj .off .csv)"},
      {"missing folder", {ico, "-o", "@/no/such/out.vtp"}, "no/such/out.vtp: output folder does not exist"},
      {"zero samples", {ico, "-o", "@/out.vtp", "--samples", "0"}, "--samples must be at least 1"},
      {"negative samples", {ico, "-o", "@/out.vtp", "--samples", "-5"}, "--samples must be at least 1"},
      {"too many samples", {ico, "-o", "@/out.vtp", "--samples", "100000000"}, "--samples must be at most"},
      {"zero threads", {ico, "-o", "@/out.vtp", "--threads", "0"}, "--threads"},
      {"zero max distance", {ico, "-o", "@/out.vtp", "--max-distance", "0"}, "--max-distance must be positive"},
      {"negative max distance", {ico, "-o", "@/out.vtp", "--max-distance", "-1"}, "--max-distance must be positive"},
      {"NaN max distance", {ico, "-o", "@/out.vtp", "--max-distance", "nan"}, "--max-distance must be positive"},
      {"file normals missing", {ico, "-o", "@/out.vtp", "--normals", "file"}, "has no vertex normals for --normals file"},
      {"unknown normals", {ico, "-o", "@/out.vtp", "--normals", "magic"}, "--normals"},
      {"per-face to ply", {ico, "-o", "@/out.ply", "--per-face"}, "out.ply: --per-face"},
      {"bent normals to obj", {ico, "-o", "@/out.obj", "--bent-normals"}, "out.obj: --bent-normals cannot be written"},
      {"no output", {ico}, "--output"},
  };
  for (const BadCase& c : cases) {
    TempDir dir;
    std::vector<std::string> args{"ao"};
    for (std::string a : c.args) {
      if (a.rfind("@", 0) == 0) a = dir.path().string() + a.substr(1);
      args.push_back(a);
    }
    const RunResult r = run_quadvis(args);
    EXPECT_EQ(r.status, 2) << c.what << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.what << ": " << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << c.what << ": not one line: " << r.err;
    EXPECT_TRUE(dir.files().empty()) << c.what << ": left " << dir.files().front();
    EXPECT_EQ(r.out, "") << c.what;
  }
}

TEST(CliAo, TheInputMeshIsNeverOverwritten) {
  TempDir dir;
  const std::string text = slurp(data_file("icosphere.off"));
  const auto in = dir.write("ico.off", text);
  const RunResult r = run_quadvis({"ao", in, "-o", in, "--samples", "4"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("is an input of this run"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(in), text);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"ico.off"});
}

}  // namespace
}  // namespace quadvis::test
