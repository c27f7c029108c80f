// A PolyData cut into pieces, and the .pvtp file that makes ParaView read the pieces as one
// dataset (io.hpp). Distributed runs write one piece per rank (tools/quadvis/distributed.hpp).
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

namespace quadvis::io {
namespace {

/// Range k of n equal parts of [0, total).
std::pair<std::size_t, std::size_t> part(std::size_t total, std::size_t k, std::size_t n) {
  return {total * k / n, total * (k + 1) / n};
}

/// The tuples `keep` (indices, in order) of `a`.
DataArray cut(const DataArray& a, const std::vector<std::uint32_t>& keep) {
  DataArray out{a.name, a.components, {}};
  std::visit(
      [&](const auto& values) {
        using V = std::decay_t<decltype(values)>;
        V kept;
        kept.reserve(keep.size() * std::size_t(a.components));
        for (const std::uint32_t i : keep)
          for (int c = 0; c < a.components; ++c) kept.push_back(values[std::size_t(i) * std::size_t(a.components) + std::size_t(c)]);
        out.values = std::move(kept);
      },
      a.values);
  return out;
}

const char* vtk_type(const DataArray& a) {
  switch (a.values.index()) {
    case 0: return "Float32";
    case 1: return "Int32";
    default: return "UInt8";
  }
}

std::string xml_escaped(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

PolyData polydata_piece(const PolyData& whole, std::size_t piece, std::size_t pieces) {
  if (pieces == 0 || piece >= pieces) throw std::invalid_argument("polydata_piece: piece out of range");
  if (whole.verts.size() || whole.lines.size())
    throw std::invalid_argument("polydata_piece: only polygons are cut into pieces");
  const auto [c0, c1] = part(whole.polys.size(), piece, pieces);
  const auto [p0, p1] = part(whole.points.size(), piece, pieces);
  std::vector<std::uint32_t> local(whole.points.size(), kInvalid);
  for (std::size_t p = p0; p < p1; ++p) local[p] = 0;
  for (std::size_t c = c0; c < c1; ++c)
    for (std::uint32_t k = whole.polys.offsets[c]; k < whole.polys.offsets[c + 1]; ++k) local[whole.polys.indices[k]] = 0;
  std::vector<std::uint32_t> points, cells;  // the whole's indices of what the piece keeps
  for (std::size_t p = 0; p < local.size(); ++p)
    if (local[p] == 0) {
      local[p] = std::uint32_t(points.size());
      points.push_back(std::uint32_t(p));
    }
  PolyData out;
  out.points.reserve(points.size());
  for (const std::uint32_t p : points) out.points.push_back(whole.points[p]);
  for (std::size_t c = c0; c < c1; ++c) {
    cells.push_back(std::uint32_t(c));
    for (std::uint32_t k = whole.polys.offsets[c]; k < whole.polys.offsets[c + 1]; ++k)
      out.polys.indices.push_back(local[whole.polys.indices[k]]);
    out.polys.offsets.push_back(std::uint32_t(out.polys.indices.size()));
  }
  for (const DataArray& a : whole.point_data) out.point_data.push_back(cut(a, points));
  for (const DataArray& a : whole.cell_data) out.cell_data.push_back(cut(a, cells));
  out.point_data.push_back({"VertexId", 1, std::vector<std::int32_t>(points.begin(), points.end())});
  out.cell_data.push_back({"PolygonId", 1, std::vector<std::int32_t>(cells.begin(), cells.end())});
  out.field_data = whole.field_data;
  return out;
}

std::filesystem::path piece_path(const std::filesystem::path& pvtp, std::size_t piece) {
  std::filesystem::path p = pvtp;
  p.replace_filename(pvtp.stem().string() + "_" + std::to_string(piece) + ".vtp");
  return p;
}

void write_pvtp(const std::filesystem::path& path, const PolyData& like, std::size_t pieces) {
  std::string xml =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"PPolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
      "  <PPolyData GhostLevel=\"0\">\n";
  const auto arrays = [&](const char* tag, const std::vector<DataArray>& list) {
    xml += std::string("    <") + tag + ">\n";
    for (const DataArray& a : list)
      xml += std::string("      <PDataArray type=\"") + vtk_type(a) + "\" Name=\"" + xml_escaped(a.name) +
             "\" NumberOfComponents=\"" + std::to_string(a.components) + "\"/>\n";
    xml += std::string("    </") + tag + ">\n";
  };
  arrays("PPointData", like.point_data);
  arrays("PCellData", like.cell_data);
  xml += "    <PPoints>\n      <PDataArray type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\"/>\n    </PPoints>\n";
  for (std::size_t k = 0; k < pieces; ++k)
    xml += "    <Piece Source=\"" + xml_escaped(piece_path(path, k).filename().string()) + "\"/>\n";
  xml += "  </PPolyData>\n</VTKFile>\n";
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f << xml;
    f.close();
    if (!f) throw RunError(path.string() + ": cannot write the file");
  });
}

}  // namespace quadvis::io
