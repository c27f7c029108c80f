// .vtp files through VTK's own writer and reader, and the atomic-output rule every writer follows.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadvis::io {
namespace {

namespace fs = std::filesystem;

/// A fresh, empty folder per test, removed afterwards.
class VtkFiles : public ::testing::Test {
protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("quadvis_vtk_test-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::vector<std::string> folder_listing() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

/// The XML part of a .vtp: everything before the raw appended bytes.
std::string xml_header(const fs::path& path) {
  const std::string text = slurp(path);
  return text.substr(0, text.find("<AppendedData"));
}

/// Eight points; two triangles, two quads and a pentagon, as an importer would store them
/// (the tracing triangles are filled too, to show they are not what gets written).
Mesh mixed_polygon_mesh() {
  Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 1, 0.5f}, {0.1f, 2, -0.25f}, {1.5f, 2.5f, 1e-40f}};
  const std::vector<std::vector<std::uint32_t>> polygons = {
      {0, 1, 4}, {0, 4, 3}, {1, 2, 5, 4}, {3, 4, 7, 6}, {4, 5, 7, 6, 3}};
  for (const auto& polygon : polygons) {
    const auto k = static_cast<std::uint32_t>(mesh.polygon_count());
    mesh.polygon_indices.insert(mesh.polygon_indices.end(), polygon.begin(), polygon.end());
    mesh.polygon_offsets.push_back(static_cast<std::uint32_t>(mesh.polygon_indices.size()));
    for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
      mesh.triangles.push_back({polygon[0], polygon[i], polygon[i + 1]});
      mesh.triangle_polygon.push_back(k);
    }
  }
  return mesh;
}

/// Every array type we write, on points and on cells, with values that expose any conversion:
/// extremes of each integer type, -0, a subnormal, non-terminating binary fractions.
PolyData rich_polydata() {
  PolyData data = to_polydata(mixed_polygon_mesh());
  const float tiny = std::numeric_limits<float>::denorm_min();
  data.point_data.push_back({"AmbientOcclusion", 1, std::vector<float>{0.0f, 1.0f, 0.1f, -0.0f, 0.333333343f, tiny, 0.5f, 0.999f}});
  std::vector<float> normals;
  for (int i = 0; i < 8; ++i) normals.insert(normals.end(), {0.1f * i, -0.2f, 0.975f});
  data.point_data.push_back({"Normals", 3, normals});
  data.point_data.push_back({"BentNormal", 3, std::vector<float>(24, 0.57735026f)});
  data.point_data.push_back({"ViewCount", 1, std::vector<std::int32_t>{0, 1, -1, std::numeric_limits<std::int32_t>::min(),
                                                                       std::numeric_limits<std::int32_t>::max(), 7, 42, 1000000}});
  data.point_data.push_back({"Seen", 1, std::vector<std::uint8_t>{0, 1, 255, 128, 0, 1, 2, 3}});
  data.cell_data.push_back({"FaceAO", 1, std::vector<float>{0.25f, 0.5f, 0.75f, 1.0f, 0.1f}});
  data.cell_data.push_back({"FaceNormal", 3, std::vector<float>{0, 0, 1, 0, 0, -1, 1, 0, 0, 0.6f, 0.8f, 0, 0, 1e-30f, 1}});
  data.cell_data.push_back({"Region", 1, std::vector<std::int32_t>{3, -4, 5, std::numeric_limits<std::int32_t>::max(), 0}});
  data.cell_data.push_back({"Corner", 3, std::vector<std::uint8_t>{0, 1, 2, 253, 254, 255, 9, 8, 7, 6, 5, 4, 3, 2, 1}});
  data.field_data.push_back({"version", std::string("0.1.0")});
  data.field_data.push_back({"options", std::string("ao --samples 256 --seed 7")});
  data.field_data.push_back({"samples", 256.0});
  data.field_data.push_back({"epsilon", 1e-6 * 1.7320508075688772});
  return data;
}

template <class T>
std::vector<std::uint64_t> bits_of(const std::vector<T>& values) {
  std::vector<std::uint64_t> out;
  for (const T v : values) {
    if constexpr (std::is_same_v<T, float>)
      out.push_back(std::bit_cast<std::uint32_t>(v));
    else
      out.push_back(static_cast<std::uint64_t>(static_cast<std::int64_t>(v)));
  }
  return out;
}

/// Same name, same type, same component count, same values bit for bit (so -0 and subnormals count).
void expect_same_arrays(const std::vector<DataArray>& expected, const std::vector<DataArray>& actual) {
  ASSERT_EQ(expected.size(), actual.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    SCOPED_TRACE(expected[i].name);
    EXPECT_EQ(expected[i].name, actual[i].name);
    EXPECT_EQ(expected[i].components, actual[i].components);
    ASSERT_EQ(expected[i].values.index(), actual[i].values.index()) << "element type changed";
    std::visit(
        [&](const auto& want) {
          using Vector = std::decay_t<decltype(want)>;
          EXPECT_EQ(bits_of(want), bits_of(std::get<Vector>(actual[i].values)));
        },
        expected[i].values);
  }
}

void expect_same_cells(const CellArray& expected, const CellArray& actual) {
  EXPECT_EQ(expected.offsets, actual.offsets);
  EXPECT_EQ(expected.indices, actual.indices);
}

TEST(VtkCellArray, AddAppendsOneCellAndItsOffset) {
  CellArray cells;
  EXPECT_EQ(cells.size(), 0u);
  cells.add({4, 5});
  cells.add({1, 2, 3, 0});
  EXPECT_EQ(cells.size(), 2u);
  EXPECT_EQ(cells.offsets, (std::vector<std::uint32_t>{0, 2, 6}));
  EXPECT_EQ(cells.indices, (std::vector<std::uint32_t>{4, 5, 1, 2, 3, 0}));
}

TEST(VtkDataArray, TuplesAreValuesOverComponents) {
  EXPECT_EQ((DataArray{"a", 3, std::vector<float>(12)}).tuples(), 4u);
  EXPECT_EQ((DataArray{"b", 1, std::vector<std::uint8_t>(5)}).tuples(), 5u);
  EXPECT_EQ((DataArray{"c", 3, std::vector<std::int32_t>{}}).tuples(), 0u);
}

TEST(VtkToPolydata, KeepsTheOriginalPolygonsNotTheTracingTriangles) {
  const Mesh mesh = mixed_polygon_mesh();
  const PolyData data = to_polydata(mesh);
  EXPECT_EQ(data.points, mesh.positions);
  ASSERT_EQ(data.polys.size(), 5u);
  EXPECT_EQ(data.polys.offsets, (std::vector<std::uint32_t>{0, 3, 6, 10, 14, 19}));
  EXPECT_EQ(data.polys.indices, mesh.polygon_indices);
  EXPECT_EQ(data.verts.size() + data.lines.size(), 0u);
  EXPECT_TRUE(data.point_data.empty() && data.cell_data.empty() && data.field_data.empty());
}

TEST_F(VtkFiles, RoundTripKeepsPointsPolygonsAndEveryArrayExactly) {
  const PolyData written = rich_polydata();
  const fs::path path = dir_ / "result.vtp";
  write_vtp(path, written);
  const PolyData read = read_vtp(path);

  ASSERT_EQ(read.points.size(), written.points.size());
  for (std::size_t i = 0; i < read.points.size(); ++i)
    for (int c = 0; c < 3; ++c)
      EXPECT_EQ(std::bit_cast<std::uint32_t>(read.points[i][c]), std::bit_cast<std::uint32_t>(written.points[i][c]))
          << "point " << i << " component " << c;
  expect_same_cells(written.polys, read.polys);
  EXPECT_EQ(read.verts.size() + read.lines.size(), 0u);
  expect_same_arrays(written.point_data, read.point_data);
  expect_same_arrays(written.cell_data, read.cell_data);

  ASSERT_EQ(read.field_data.size(), written.field_data.size());
  for (std::size_t i = 0; i < written.field_data.size(); ++i) {
    EXPECT_EQ(read.field_data[i].name, written.field_data[i].name);
    EXPECT_EQ(read.field_data[i].value, written.field_data[i].value) << written.field_data[i].name;
  }
}

TEST_F(VtkFiles, LineCellsRoundTripWithTheirCellData) {
  // The shape of a line-of-sight result: one line cell per segment, per-segment arrays.
  PolyData written;
  written.points = {{0, 0, 0}, {1, 1, 1}, {2, 0, 0}, {3, 3, 3}, {5, 5, 5}};
  written.verts.add({4});
  written.lines.add({0, 1});
  written.lines.add({2, 3});
  written.cell_data.push_back({"Visible", 1, std::vector<std::uint8_t>{1, 1, 0}});
  written.cell_data.push_back({"HitDistance", 1, std::vector<float>{0.0f, -1.0f, 2.5f}});
  written.cell_data.push_back({"HitTriangle", 1, std::vector<std::int32_t>{-1, -1, 17}});
  const fs::path path = dir_ / "los.vtp";
  write_vtp(path, written);
  const PolyData read = read_vtp(path);
  expect_same_cells(written.verts, read.verts);
  expect_same_cells(written.lines, read.lines);
  EXPECT_EQ(read.polys.size(), 0u);
  expect_same_arrays(written.cell_data, read.cell_data);
}

TEST_F(VtkFiles, FileIsBinaryAppendedZlibCompressedWithFloat32PointsAndInt32Cells) {
  const fs::path path = dir_ / "result.vtp";
  write_vtp(path, rich_polydata());
  const std::string header = xml_header(path);
  EXPECT_NE(header.find("compressor=\"vtkZLibDataCompressor\""), std::string::npos) << header;
  EXPECT_NE(header.find("format=\"appended\""), std::string::npos) << header;
  EXPECT_EQ(header.find("format=\"ascii\""), std::string::npos) << header;
  EXPECT_EQ(header.find("format=\"binary\""), std::string::npos) << header;
  EXPECT_NE(slurp(path).find("<AppendedData encoding=\"raw\">"), std::string::npos);
  const std::string points = header.substr(header.find("<Points>"));
  EXPECT_EQ(points.find("<DataArray type=\"Float32\""), points.find("<DataArray")) << points.substr(0, 200);
  // The polygons' connectivity and offsets in 32 bits (VTK's vtkIdType would make them Int64).
  const std::string polys = header.substr(header.find("<Polys>"));
  EXPECT_EQ(polys.find("<DataArray type=\"Int32\" Name=\"connectivity\""), polys.find("<DataArray")) << polys.substr(0, 300);
  EXPECT_NE(polys.find("<DataArray type=\"Int32\" Name=\"offsets\""), std::string::npos) << polys.substr(0, 300);
}

TEST_F(VtkFiles, ArrayTypesAndNormalsAttributeAreDeclaredInTheFile) {
  const fs::path path = dir_ / "result.vtp";
  write_vtp(path, rich_polydata());
  const std::string header = xml_header(path);
  EXPECT_NE(header.find("<PointData Normals=\"Normals\">"), std::string::npos) << header;
  for (const char* declaration :
       {"type=\"Float32\" Name=\"AmbientOcclusion\"", "type=\"Float32\" Name=\"Normals\" NumberOfComponents=\"3\"",
        "type=\"Int32\" Name=\"ViewCount\"", "type=\"UInt8\" Name=\"Seen\"", "type=\"UInt8\" Name=\"Corner\" NumberOfComponents=\"3\"",
        "type=\"String\" Name=\"version\"", "type=\"Float64\" Name=\"samples\""})
    EXPECT_NE(header.find(declaration), std::string::npos) << declaration << "\n" << header;
}

TEST_F(VtkFiles, WritingIsDeterministic) {
  write_vtp(dir_ / "a.vtp", rich_polydata());
  write_vtp(dir_ / "b.vtp", rich_polydata());
  EXPECT_EQ(slurp(dir_ / "a.vtp"), slurp(dir_ / "b.vtp"));
}

TEST_F(VtkFiles, MissingOutputFolderIsInputErrorAndLeavesNoFile) {
  const fs::path path = dir_ / "no-such-folder" / "result.vtp";
  try {
    write_vtp(path, rich_polydata());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path.string() + ": output folder does not exist");
  }
  EXPECT_FALSE(fs::exists(dir_ / "no-such-folder"));
  EXPECT_TRUE(folder_listing().empty());
}

TEST_F(VtkFiles, OutputFolderThatIsAFileIsInputError) {
  spit(dir_ / "plain", "x");
  EXPECT_THROW(write_vtp(dir_ / "plain" / "result.vtp", rich_polydata()), InputError);
  EXPECT_EQ(folder_listing(), std::vector<std::string>{"plain"});
}

TEST_F(VtkFiles, WriterFailureIsRunErrorLeavesNoFileAndPrintsNothing) {
  // /proc/self exists as a folder, but nobody, not even root, can create a file in it: the one
  // way to make VTK's writer itself fail that works whoever runs the tests.
  const fs::path folder = "/proc/self";
  if (!fs::is_directory(folder)) GTEST_SKIP() << "needs /proc";
  const fs::path path = folder / "quadvis_test.vtp";
  ::testing::internal::CaptureStderr();
  try {
    write_vtp(path, rich_polydata());
    ::testing::internal::GetCapturedStderr();
    FAIL() << "expected RunError";
  } catch (const RunError& e) {
    const std::string printed = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(printed, "") << "VTK's own messages must not reach the user";
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path.string() + ": cannot write VTK file", 0), 0u) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST_F(VtkFiles, WriteAtomicallyLeavesAnExistingFileUntouchedWhenTheWriterThrows) {
  const fs::path path = dir_ / "result.vtp";
  spit(path, "the previous result");
  fs::path seen_tmp;
  EXPECT_THROW(write_atomically(path,
                                [&](const fs::path& tmp) {
                                  seen_tmp = tmp;
                                  spit(tmp, "half of a new res");
                                  throw std::runtime_error("interrupted");
                                }),
               std::runtime_error);
  EXPECT_EQ(slurp(path), "the previous result");
  EXPECT_FALSE(seen_tmp.empty());
  EXPECT_FALSE(fs::exists(seen_tmp));
  EXPECT_EQ(folder_listing(), std::vector<std::string>{"result.vtp"});
}

TEST_F(VtkFiles, WriteAtomicallyWritesBesideTheTargetThenReplacesIt) {
  const fs::path path = dir_ / "mesh.ply";
  spit(path, "old");
  fs::path seen_tmp;
  write_atomically(path, [&](const fs::path& tmp) {
    seen_tmp = tmp;
    EXPECT_FALSE(fs::exists(tmp));
    EXPECT_EQ(slurp(path), "old") << "the target must not change before the rename";
    spit(tmp, "new");
  });
  EXPECT_EQ(slurp(path), "new");
  EXPECT_EQ(seen_tmp.parent_path(), path.parent_path()) << "same folder, so the rename is atomic";
  EXPECT_EQ(seen_tmp.extension(), ".ply") << "writers that pick the format by extension need it";
  EXPECT_EQ(seen_tmp.filename().string().front(), '.');
  EXPECT_EQ(folder_listing(), std::vector<std::string>{"mesh.ply"});
}

TEST_F(VtkFiles, WriteAtomicallyGivesEachCallItsOwnTemporary) {
  const fs::path path = dir_ / "out.csv";
  fs::path first, second;
  write_atomically(path, [&](const fs::path& tmp) { first = tmp; spit(tmp, "1"); });
  write_atomically(path, [&](const fs::path& tmp) { second = tmp; spit(tmp, "2"); });
  EXPECT_NE(first, second);
  EXPECT_EQ(slurp(path), "2");
}

TEST_F(VtkFiles, WriteAtomicallyInTheCurrentFolderForABareFileName) {
  const fs::path previous = fs::current_path();
  fs::current_path(dir_);
  write_atomically("bare.txt", [](const fs::path& tmp) { spit(tmp, "ok"); });
  fs::current_path(previous);
  EXPECT_EQ(slurp(dir_ / "bare.txt"), "ok");
}

TEST_F(VtkFiles, WriterThatProducesNoFileIsRunError) {
  EXPECT_THROW(write_atomically(dir_ / "x.vtp", [](const fs::path&) {}), RunError);
  EXPECT_TRUE(folder_listing().empty());
}

TEST_F(VtkFiles, ArrayWithWrongTupleCountIsRejectedByNameBeforeAnyFile) {
  PolyData data = rich_polydata();
  data.point_data.push_back({"TooShort", 1, std::vector<float>(7)});
  try {
    write_vtp(dir_ / "result.vtp", data);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("\"TooShort\""), std::string::npos) << e.what();
  }
  data = rich_polydata();
  data.cell_data.push_back({"PerTriangleNotPerPolygon", 1, std::vector<std::int32_t>(6)});
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  data = rich_polydata();
  data.point_data.push_back({"Ragged", 3, std::vector<std::uint8_t>(25)});
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  EXPECT_TRUE(folder_listing().empty());
}

TEST_F(VtkFiles, MalformedCellsAndNormalsAreRejected) {
  PolyData data = rich_polydata();
  data.polys.indices.back() = 8;  // one past the last point
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  data = rich_polydata();
  data.polys.offsets.back() = 18;
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  data = rich_polydata();
  data.point_data[1].values = std::vector<std::int32_t>(24);  // "Normals" as integers
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  data = rich_polydata();
  data.point_data.push_back(data.point_data.front());  // a name used twice
  EXPECT_THROW(write_vtp(dir_ / "result.vtp", data), std::invalid_argument);
  EXPECT_TRUE(folder_listing().empty());
}

/// read_vtp(path) must throw InputError naming the file, on one line, with nothing on stderr.
void expect_read_input_error(const fs::path& path) {
  ::testing::internal::CaptureStderr();
  try {
    read_vtp(path);
    ::testing::internal::GetCapturedStderr();
    ADD_FAILURE() << "expected InputError for " << path;
  } catch (const InputError& e) {
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << "VTK's own messages must not reach the user";
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path.string() + ": ", 0), 0u) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

TEST_F(VtkFiles, ReadingAMissingFileIsInputError) { expect_read_input_error(dir_ / "absent.vtp"); }

TEST_F(VtkFiles, ReadingANonVtkFileIsInputError) {
  spit(dir_ / "mesh.vtp", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_read_input_error(dir_ / "mesh.vtp");
}

TEST_F(VtkFiles, ReadingAnotherVtkDatasetTypeIsInputError) {
  spit(dir_ / "grid.vtu", "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n"
                          "<UnstructuredGrid></UnstructuredGrid>\n</VTKFile>\n");
  expect_read_input_error(dir_ / "grid.vtu");
}

TEST_F(VtkFiles, ReadingATruncatedFileIsInputError) {
  const fs::path good = dir_ / "good.vtp";
  write_vtp(good, rich_polydata());
  const std::string bytes = slurp(good);
  spit(dir_ / "cut-in-xml.vtp", bytes.substr(0, bytes.find("<PointData")));
  expect_read_input_error(dir_ / "cut-in-xml.vtp");
  spit(dir_ / "cut-in-data.vtp", bytes.substr(0, bytes.find("<AppendedData") + 40));
  expect_read_input_error(dir_ / "cut-in-data.vtp");
}

TEST_F(VtkFiles, ReadingAFileWithCorruptCompressedDataIsInputError) {
  const fs::path good = dir_ / "good.vtp";
  write_vtp(good, rich_polydata());
  std::string bytes = slurp(good);
  const std::size_t data = bytes.find('_', bytes.find("<AppendedData")) + 1;  // raw bytes follow '_'
  ASSERT_LT(data + 200, bytes.size());
  for (std::size_t k = 60; k < 200; ++k) bytes[data + k] = static_cast<char>(bytes[data + k] ^ 0x5a);
  spit(dir_ / "corrupt.vtp", bytes);
  expect_read_input_error(dir_ / "corrupt.vtp");
}

TEST_F(VtkFiles, ReadingAFolderIsInputError) { expect_read_input_error(dir_); }

TEST_F(VtkFiles, WritingOntoAFolderIsInputError) {
  fs::create_directory(dir_ / "taken.vtp");
  EXPECT_THROW(write_vtp(dir_ / "taken.vtp", rich_polydata()), InputError);
  EXPECT_EQ(folder_listing(), std::vector<std::string>{"taken.vtp"});
  EXPECT_TRUE(fs::is_empty(dir_ / "taken.vtp"));
}

TEST_F(VtkFiles, ATargetNameNearTheLengthLimitStillWorks) {
  // 251 + ".vtp" = 255 bytes, the most a Linux file name may have: the temporary's name, which
  // adds ".tmp-<pid>-<n>", must be shortened rather than fail.
  const fs::path path = dir_ / (std::string(251, 'n') + ".vtp");
  write_vtp(path, rich_polydata());
  EXPECT_EQ(read_vtp(path).points.size(), 8u);
  EXPECT_EQ(folder_listing(), std::vector<std::string>{path.filename().string()});
}

}  // namespace
}  // namespace quadvis::io
