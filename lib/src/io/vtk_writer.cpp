// VTK XML PolyData (.vtp) in and out. The only file of the project where VTK types appear:
// everything else sees io::PolyData, built from our own vectors.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <vtkAbstractArray.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkErrorCode.h>
#include <vtkFieldData.h>
#include <vtkFloatArray.h>
#include <vtkIntArray.h>
#include <vtkLogger.h>
#include <vtkNew.h>
#include <vtkObjectFactory.h>
#include <vtkOutputWindow.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkType.h>
#include <vtkTypeInt32Array.h>
#include <vtkTypeInt64Array.h>
#include <vtkUnsignedCharArray.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLPolyDataWriter.h>

#include <algorithm>
#include <charconv>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <vector>

namespace quadvis::io {

void CellArray::add(std::initializer_list<std::uint32_t> cell) {
  indices.insert(indices.end(), cell.begin(), cell.end());
  offsets.push_back(static_cast<std::uint32_t>(indices.size()));
}

std::size_t DataArray::tuples() const {
  if (components <= 0) return 0;
  const std::size_t n = std::visit([](const auto& v) { return v.size(); }, values);
  return n / static_cast<std::size_t>(components);
}

PolyData to_polydata(const Mesh& mesh) {
  PolyData data;
  data.points = mesh.positions;
  data.polys.offsets = mesh.polygon_offsets;
  data.polys.indices = mesh.polygon_indices;
  return data;
}

namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// VTK reports problems by printing them through the process-wide vtkOutputWindow (to stderr by
// default), often from objects inside the pipeline we never see (the XML parser, the executive).
// VTK 9.1 also sends every error to vtkLogger (loguru), which prints it to stderr itself, in
// colour, with a time stamp, whatever the output window does. The user must see our one-line
// message only, so while we call VTK the output window is replaced by one that keeps the text
// (the first error becomes the detail of our message) and vtkLogger's stderr output is off.
// Both are process-wide: a mutex keeps two of our calls from swapping them at once.

class CapturingOutputWindow : public vtkOutputWindow {
public:
  static CapturingOutputWindow* New();
  vtkTypeMacro(CapturingOutputWindow, vtkOutputWindow)

  void DisplayText(const char* text) override { keep(other_, text); }
  void DisplayErrorText(const char* text) override { keep(errors_, text); }
  void DisplayWarningText(const char* text) override { keep(other_, text); }
  void DisplayGenericWarningText(const char* text) override { keep(other_, text); }
  void DisplayDebugText(const char* text) override { keep(other_, text); }

  bool has_errors() const { return !errors_.empty(); }

  /// The first error's own words, on one line: VTK's text is "ERROR: In <source file>, line N\n
  /// <class> (0x...): <message>\n\n"; the source location and object address mean nothing to a user.
  std::string first_error() const {
    if (errors_.empty()) return {};
    std::string text = errors_.front();
    if (const auto nl = text.find('\n'); text.rfind("ERROR: In ", 0) == 0 && nl != std::string::npos)
      text.erase(0, nl + 1);
    if (const auto tag = text.find("): "); tag != std::string::npos && tag < 80) text.erase(0, tag + 3);
    std::replace(text.begin(), text.end(), '\n', ' ');
    while (!text.empty() && (text.back() == ' ' || text.back() == '\r')) text.pop_back();
    return text;
  }

protected:
  CapturingOutputWindow() = default;

private:
  static void keep(std::vector<std::string>& into, const char* text) { into.emplace_back(text ? text : ""); }
  std::vector<std::string> errors_;
  std::vector<std::string> other_;
};

vtkStandardNewMacro(CapturingOutputWindow);

std::mutex& vtk_mutex() {
  static std::mutex mutex;
  return mutex;
}

/// Installs a CapturingOutputWindow and mutes vtkLogger on stderr for its lifetime; restores both.
class VtkMessageCapture {
public:
  VtkMessageCapture()
      : lock_(vtk_mutex()),
        previous_(vtkOutputWindow::GetInstance()),
        // vtkLogger has no getter for the stderr level; with no log callbacks registered (we
        // register none) the cut-off it reports is that level.
        previous_verbosity_(vtkLogger::GetCurrentVerbosityCutoff()) {
    vtkOutputWindow::SetInstance(window_);
    vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);
  }
  ~VtkMessageCapture() {
    vtkLogger::SetStderrVerbosity(previous_verbosity_);
    vtkOutputWindow::SetInstance(previous_);
  }
  VtkMessageCapture(const VtkMessageCapture&) = delete;
  VtkMessageCapture& operator=(const VtkMessageCapture&) = delete;

  const CapturingOutputWindow& window() const { return *window_; }

private:
  std::lock_guard<std::mutex> lock_;
  vtkSmartPointer<vtkOutputWindow> previous_;  // keeps the default window alive meanwhile
  vtkLogger::Verbosity previous_verbosity_;
  vtkNew<CapturingOutputWindow> window_;
};

/// vtkErrorCode::GetStringFromErrorCode lives in VTK::CommonMisc, which the project does not
/// link; and below FirstVTKErrorCode VTK stores a plain errno (the writer does on open failure).
std::string describe_error_code(unsigned long code) {
  switch (code) {
    case vtkErrorCode::NoError: return {};
    case vtkErrorCode::FileNotFoundError: return "file not found";
    case vtkErrorCode::CannotOpenFileError: return "cannot open file";
    case vtkErrorCode::UnrecognizedFileTypeError: return "unrecognized file type";
    case vtkErrorCode::PrematureEndOfFileError: return "premature end of file";
    case vtkErrorCode::FileFormatError: return "file format error";
    case vtkErrorCode::NoFileNameError: return "no file name";
    case vtkErrorCode::OutOfDiskSpaceError: return "out of disk space";
    default:
      if (code < vtkErrorCode::FirstVTKErrorCode) return std::generic_category().message(static_cast<int>(code));
      return "VTK error " + std::to_string(code);
  }
}

std::string with_detail(std::string message, const std::string& detail) {
  if (!detail.empty()) message += " (" + detail + ")";
  return message;
}

// ------------------------------------------------------------------------------ validation

void check_cells(const CellArray& cells, const char* kind, std::size_t point_count) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument(std::string("PolyData ") + kind + ": " + why);
  };
  if (cells.offsets.empty() || cells.offsets.front() != 0) fail("offsets must start with 0");
  if (!std::is_sorted(cells.offsets.begin(), cells.offsets.end())) fail("offsets must not decrease");
  if (cells.offsets.back() != cells.indices.size())
    fail("last offset " + std::to_string(cells.offsets.back()) + " != " +
         std::to_string(cells.indices.size()) + " indices");
  for (const std::uint32_t i : cells.indices)
    if (i >= point_count)
      fail("point index " + std::to_string(i) + " out of range (" + std::to_string(point_count) + " points)");
}

void check_arrays(const std::vector<DataArray>& arrays, const char* kind, std::size_t expected_tuples) {
  std::set<std::string> names;
  for (const DataArray& a : arrays) {
    const auto fail = [&](const std::string& why) {
      throw std::invalid_argument(std::string(kind) + " array \"" + a.name + "\": " + why);
    };
    if (a.name.empty()) fail("has no name");
    if (!names.insert(a.name).second) fail("name used twice");
    if (a.components < 1) fail("components must be at least 1");
    const std::size_t values = std::visit([](const auto& v) { return v.size(); }, a.values);
    if (values % static_cast<std::size_t>(a.components) != 0)
      fail(std::to_string(values) + " values is not a multiple of " + std::to_string(a.components) +
           " components");
    if (a.tuples() != expected_tuples)
      fail(std::to_string(a.tuples()) + " tuples, expected " + std::to_string(expected_tuples));
  }
}

void check_polydata(const PolyData& data) {
  const std::size_t n = data.points.size();
  check_cells(data.verts, "verts", n);
  check_cells(data.lines, "lines", n);
  check_cells(data.polys, "polys", n);
  check_arrays(data.point_data, "point data", n);
  // VTK numbers cells verts first, then lines, then polys: cell data covers all of them.
  check_arrays(data.cell_data, "cell data", data.verts.size() + data.lines.size() + data.polys.size());
  for (const DataArray& a : data.point_data)
    if (a.name == "Normals" && (a.components != 3 || !std::holds_alternative<std::vector<float>>(a.values)))
      throw std::invalid_argument("point data array \"Normals\": must be float with 3 components");
  std::set<std::string> names;
  for (const FieldEntry& f : data.field_data) {
    if (f.name.empty()) throw std::invalid_argument("field data entry has no name");
    if (!names.insert(f.name).second)
      throw std::invalid_argument("field data entry \"" + f.name + "\": name used twice");
  }
}

// ------------------------------------------------------------------------------ ours → VTK

// The VTK arrays are views of `data`'s own arrays, not copies: the writer only reads them, and
// the vtkPolyData lives only while write_vtp writes `data` (on 3.3M triangles copying them took
// 0.4 s of a 2.3 s write, most of it first touches of the copies' fresh pages).

/// A VTK array over `count` values at `values`, which VTK neither frees (save = 1) nor writes.
template <class VtkArray, class T>
vtkSmartPointer<VtkArray> view_of(const T* values, std::size_t count, int components) {
  static_assert(std::is_same_v<typename VtkArray::ValueType, T>, "array type must keep its width");
  auto array = vtkSmartPointer<VtkArray>::New();
  array->SetNumberOfComponents(components);
  array->SetArray(const_cast<T*>(values), static_cast<vtkIdType>(count), 1);
  return array;
}

template <class VtkArray, class T>
vtkSmartPointer<vtkAbstractArray> view_of(const std::string& name, int components, const std::vector<T>& values) {
  auto array = view_of<VtkArray>(values.data(), values.size(), components);
  array->SetName(name.c_str());
  return array;
}

vtkSmartPointer<vtkAbstractArray> to_vtk(const DataArray& a) {
  if (const auto* f = std::get_if<std::vector<float>>(&a.values)) return view_of<vtkFloatArray>(a.name, a.components, *f);
  if (const auto* i = std::get_if<std::vector<std::int32_t>>(&a.values))
    return view_of<vtkIntArray>(a.name, a.components, *i);
  return view_of<vtkUnsignedCharArray>(a.name, a.components, std::get<std::vector<std::uint8_t>>(a.values));
}

/// Cells whose offsets and indices all fit an Int32 (offsets ascend: the last is the largest)
/// are viewed as VTK's 32-bit cell storage (the file's `connectivity` and `offsets` are then
/// Int32: half the bytes of vtkIdType's Int64); others are copied to 64-bit storage.
vtkSmartPointer<vtkCellArray> to_vtk(const CellArray& cells) {
  constexpr std::uint32_t max32 = std::numeric_limits<std::int32_t>::max();
  const bool fits32 = cells.offsets.back() <= max32 &&
                      std::all_of(cells.indices.begin(), cells.indices.end(), [](std::uint32_t i) { return i <= max32; });
  auto result = vtkSmartPointer<vtkCellArray>::New();
  if (fits32) {
    // uint32 values below 2^31 read as int32 are the same numbers (and may alias: same width).
    const auto as32 = [](const std::vector<std::uint32_t>& v) {
      return view_of<vtkTypeInt32Array>(reinterpret_cast<const std::int32_t*>(v.data()), v.size(), 1);
    };
    result->SetData(as32(cells.offsets).Get(), as32(cells.indices).Get());
    return result;
  }
  const auto copy64 = [](const std::vector<std::uint32_t>& v) {
    auto array = vtkSmartPointer<vtkTypeInt64Array>::New();
    array->SetNumberOfValues(static_cast<vtkIdType>(v.size()));
    std::copy(v.begin(), v.end(), array->GetPointer(0));
    return array;
  };
  result->SetData(copy64(cells.offsets).Get(), copy64(cells.indices).Get());
  return result;
}

vtkSmartPointer<vtkPolyData> to_vtk(const PolyData& data) {
  auto poly = vtkSmartPointer<vtkPolyData>::New();

  static_assert(sizeof(Vec3f) == 3 * sizeof(float));
  vtkNew<vtkPoints> points;
  points->SetData(view_of<vtkFloatArray>(reinterpret_cast<const float*>(data.points.data()), 3 * data.points.size(), 3));
  poly->SetPoints(points);
  if (data.verts.size() > 0) poly->SetVerts(to_vtk(data.verts));
  if (data.lines.size() > 0) poly->SetLines(to_vtk(data.lines));
  if (data.polys.size() > 0) poly->SetPolys(to_vtk(data.polys));

  for (const DataArray& a : data.point_data) poly->GetPointData()->AddArray(to_vtk(a));
  // Added in order first, then marked: SetNormals would also work but is a second code path
  // for one array; marking keeps the arrays in the caller's order in the file.
  for (const DataArray& a : data.point_data)
    if (a.name == "Normals") poly->GetPointData()->SetActiveNormals("Normals");
  for (const DataArray& a : data.cell_data) poly->GetCellData()->AddArray(to_vtk(a));

  for (const FieldEntry& f : data.field_data) {
    if (const auto* s = std::get_if<std::string>(&f.value)) {
      vtkNew<vtkStringArray> array;
      array->SetName(f.name.c_str());
      array->InsertNextValue(*s);
      poly->GetFieldData()->AddArray(array);
    } else {
      vtkNew<vtkDoubleArray> array;
      array->SetName(f.name.c_str());
      array->InsertNextValue(std::get<double>(f.value));
      poly->GetFieldData()->AddArray(array);
    }
  }
  return poly;
}

// ------------------------------------------------------------------------------ VTK → ours

template <class T, class VtkArray>
std::vector<T> copy_values(vtkDataArray* source) {
  std::vector<T> out(static_cast<std::size_t>(source->GetNumberOfValues()));
  if (auto* exact = VtkArray::SafeDownCast(source)) {
    if (!out.empty()) std::memcpy(out.data(), exact->GetPointer(0), out.size() * sizeof(T));
    return out;
  }
  // Other VTK types are converted (see read_vtp): values go through double, exact for ints
  // up to 2^53, rounded for double → float.
  const int comps = source->GetNumberOfComponents();
  for (vtkIdType t = 0, k = 0; t < source->GetNumberOfTuples(); ++t)
    for (int c = 0; c < comps; ++c) out[static_cast<std::size_t>(k++)] = static_cast<T>(source->GetComponent(t, c));
  return out;
}

std::vector<DataArray> from_vtk(vtkFieldData* attributes) {
  std::vector<DataArray> out;
  for (int i = 0; i < attributes->GetNumberOfArrays(); ++i) {
    vtkDataArray* source = attributes->GetArray(i);  // null for string arrays: skipped
    if (!source) continue;
    DataArray a;
    a.name = source->GetName() ? source->GetName() : "";
    a.components = source->GetNumberOfComponents();
    switch (source->GetDataType()) {
      case VTK_UNSIGNED_CHAR:
        a.values = copy_values<std::uint8_t, vtkUnsignedCharArray>(source);
        break;
      case VTK_INT:
      case VTK_SHORT:
      case VTK_UNSIGNED_SHORT:
      case VTK_CHAR:
      case VTK_SIGNED_CHAR:
        a.values = copy_values<std::int32_t, vtkIntArray>(source);
        break;
      default:  // float, and every type whose values an int32 cannot hold
        a.values = copy_values<float, vtkFloatArray>(source);
        break;
    }
    out.push_back(std::move(a));
  }
  return out;
}

CellArray from_vtk(vtkCellArray* cells, const fs::path& path) {
  CellArray out;
  if (!cells || cells->GetNumberOfCells() == 0) return out;
  cells->ConvertTo64BitStorage();  // one code path whatever width the file had
  const vtkTypeInt64* offsets = cells->GetOffsetsArray64()->GetPointer(0);
  const vtkTypeInt64* indices = cells->GetConnectivityArray64()->GetPointer(0);
  const vtkIdType cell_count = cells->GetNumberOfCells();
  const vtkIdType index_count = cells->GetNumberOfConnectivityIds();
  constexpr vtkTypeInt64 max_index = std::numeric_limits<std::uint32_t>::max();
  if (index_count > max_index) throw InputError(path.string() + ": too many cell indices for quadvis");
  out.offsets.resize(static_cast<std::size_t>(cell_count) + 1);
  for (vtkIdType k = 0; k <= cell_count; ++k) out.offsets[static_cast<std::size_t>(k)] = static_cast<std::uint32_t>(offsets[k]);
  out.indices.resize(static_cast<std::size_t>(index_count));
  for (vtkIdType k = 0; k < index_count; ++k) {
    if (indices[k] < 0 || indices[k] > max_index) throw InputError(path.string() + ": cell index out of range");
    out.indices[static_cast<std::size_t>(k)] = static_cast<std::uint32_t>(indices[k]);
  }
  return out;
}

std::vector<FieldEntry> field_entries_from_vtk(vtkFieldData* fields) {
  std::vector<FieldEntry> out;
  if (!fields) return out;
  for (int i = 0; i < fields->GetNumberOfArrays(); ++i) {
    vtkAbstractArray* array = fields->GetAbstractArray(i);
    if (!array || !array->GetName() || array->GetNumberOfValues() != 1) continue;  // not a FieldEntry
    if (auto* s = vtkStringArray::SafeDownCast(array))
      out.push_back({array->GetName(), s->GetValue(0)});
    else if (auto* d = vtkDataArray::SafeDownCast(array))
      out.push_back({array->GetName(), d->GetComponent(0, 0)});
  }
  return out;
}

// ------------------------------------------------------------------------------ sanity check

/// VTK 9.1's parser believes the block count and sizes in each appended array's header and
/// allocates what they say before reading: a .vtp with a few corrupted bytes there took over a
/// minute and most of a gigabyte before failing. So the headers of raw appended data are checked
/// against the file's size first. Returns the problem, or "" when the headers are plausible
/// (what they promise fits in the file; zlib cannot expand by more than about 1032:1).
std::string check_appended_headers(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const auto file_size = static_cast<std::uint64_t>(in.tellg());
  in.seekg(0);
  // The XML part, up to the start of the raw bytes; bounded, so a file without it costs little.
  constexpr std::size_t kMaxXml = 64u << 20;
  std::string xml;
  std::size_t tag = std::string::npos;
  for (char chunk[1 << 16]; tag == std::string::npos && xml.size() < kMaxXml && in;) {
    in.read(chunk, sizeof chunk);
    xml.append(chunk, static_cast<std::size_t>(in.gcount()));
    tag = xml.find("<AppendedData");
  }
  if (tag == std::string::npos) return {};  // no appended data: VTK's inline parsing is bounded
  const std::size_t tag_end = xml.find('>', tag);
  if (tag_end == std::string::npos) return "unterminated AppendedData element";
  if (xml.compare(tag, tag_end - tag, "<AppendedData encoding=\"raw\"") != 0) return {};  // base64: not ours
  const std::size_t marker = xml.find('_', tag_end);
  if (marker == std::string::npos) return "appended data has no start marker";
  const std::uint64_t data_begin = marker + 1;
  const std::string_view head(xml.data(), tag);
  const std::uint64_t word = head.find("header_type=\"UInt64\"") != std::string_view::npos ? 8 : 4;
  const bool compressed = head.find("compressor=\"") != std::string_view::npos;
  if (head.find("byte_order=\"BigEndian\"") != std::string_view::npos) return {};  // not ours either

  in.clear();
  const auto read_words = [&](std::uint64_t at, std::uint64_t count, std::vector<std::uint64_t>& out) {
    out.assign(count, 0);
    in.seekg(static_cast<std::streamoff>(at));
    for (std::uint64_t k = 0; k < count; ++k) {
      unsigned char b[8] = {};
      in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(word));
      for (std::uint64_t i = word; i-- > 0;) out[k] = out[k] << 8 | b[i];  // little endian, as we write
    }
    return static_cast<bool>(in);
  };

  std::vector<std::uint64_t> words;
  for (std::size_t pos = head.find(" offset=\""); pos != std::string_view::npos; pos = head.find(" offset=\"", pos + 1)) {
    std::uint64_t offset = 0;
    const char* first = head.data() + pos + 9;
    if (std::from_chars(first, head.data() + head.size(), offset).ec != std::errc()) return "unreadable array offset";
    if (offset > file_size || data_begin + offset + word > file_size) return "array offset beyond the end of the file";
    const std::uint64_t at = data_begin + offset, room = file_size - at;
    if (!compressed) {
      if (!read_words(at, 1, words) || words[0] > room - word) return "array size beyond the end of the file";
      continue;
    }
    if (room < 3 * word || !read_words(at, 3, words)) return "truncated compression header";
    const std::uint64_t blocks = words[0], block_size = words[1], last_size = words[2];
    if (blocks > room / word - 3) return "corrupt compression header (block count)";
    if (!read_words(at + 3 * word, blocks, words)) return "truncated compression header";
    std::uint64_t packed = 0;
    for (const std::uint64_t w : words) packed += w;
    if (packed > room - (3 + blocks) * word) return "compressed blocks beyond the end of the file";
    const std::uint64_t unpacked = blocks == 0 ? 0 : (blocks - 1) * block_size + (last_size ? last_size : block_size);
    if (block_size > (std::uint64_t(1) << 40) || unpacked / 1100 > packed + 1024)
      return "corrupt compression header (sizes)";
  }
  return {};
}

}  // namespace

void write_vtp(const fs::path& path, const PolyData& data) {
  check_polydata(data);  // before any file is touched: a wrong array is a programming error
  write_atomically(path, [&](const fs::path& tmp) {
    VtkMessageCapture capture;
    const vtkSmartPointer<vtkPolyData> poly = to_vtk(data);
    vtkNew<vtkXMLPolyDataWriter> writer;
    writer->SetInputData(poly);
    writer->SetFileName(tmp.c_str());
    writer->SetDataModeToAppended();
    writer->EncodeAppendedDataOff();  // raw bytes: base64 would make the file a third larger
    writer->SetCompressorTypeToZLib();
    writer->SetCompressionLevel(1);
    const int ok = writer->Write();
    const unsigned long code = writer->GetErrorCode();
    if (!ok || code != vtkErrorCode::NoError || capture.window().has_errors()) {
      // The code, when there is one, says why in a few words; VTK's text names the temporary file.
      std::string detail = describe_error_code(code);
      if (detail.empty()) detail = capture.window().first_error();
      throw RunError(with_detail(path.string() + ": cannot write VTK file", detail));
    }
  });
}

// Arrays of our three types come back as they were written. Arrays of other VTK types (from
// files we did not write) are converted: small integer types to int32, the rest (double,
// 64-bit integers, ...) to float; string arrays in point or cell data and triangle strips are
// skipped; field data keeps the one-value arrays (strings and numbers, the latter as double).
PolyData read_vtp(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a file");
  if (!std::ifstream(path, std::ios::binary)) throw InputError(path.string() + ": cannot open for reading");

  VtkMessageCapture capture;
  vtkNew<vtkXMLPolyDataReader> reader;
  // CanReadFile looks at the XML header only: it rejects other files without parser noise.
  if (!reader->CanReadFile(path.c_str()))
    throw InputError(path.string() + ": not a VTK XML PolyData (.vtp) file");
  if (const std::string problem = check_appended_headers(path); !problem.empty())
    throw InputError(path.string() + ": cannot read VTK file (" + problem + ")");
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkPolyData* poly = reader->GetOutput();
  if (reader->GetErrorCode() != vtkErrorCode::NoError || capture.window().has_errors() || !poly) {
    std::string detail = capture.window().first_error();
    if (detail.empty() && reader->GetErrorCode() != vtkErrorCode::NoError)
      detail = describe_error_code(reader->GetErrorCode());
    throw InputError(with_detail(path.string() + ": cannot read VTK file", detail));
  }

  PolyData data;
  if (vtkPoints* points = poly->GetPoints()) {
    data.points.resize(static_cast<std::size_t>(points->GetNumberOfPoints()));
    for (vtkIdType i = 0; i < points->GetNumberOfPoints(); ++i) {
      double p[3];
      points->GetPoint(i, p);  // float → double → float is exact
      data.points[static_cast<std::size_t>(i)] = {static_cast<float>(p[0]), static_cast<float>(p[1]),
                                                  static_cast<float>(p[2])};
    }
  }
  data.verts = from_vtk(poly->GetVerts(), path);
  data.lines = from_vtk(poly->GetLines(), path);
  data.polys = from_vtk(poly->GetPolys(), path);
  for (const CellArray* cells : {&data.verts, &data.lines, &data.polys})
    for (const std::uint32_t i : cells->indices)
      if (i >= data.points.size()) throw InputError(path.string() + ": cell refers to a missing point");
  data.point_data = from_vtk(poly->GetPointData());
  data.cell_data = from_vtk(poly->GetCellData());
  data.field_data = field_entries_from_vtk(poly->GetFieldData());
  return data;
}

}  // namespace quadvis::io
