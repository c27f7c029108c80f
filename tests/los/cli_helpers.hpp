#pragma once
// What the end-to-end tests of `los` and `visibility` share: CSV text in and out, and the peak
// memory of a run of the binary (RunResult::peak_kib).
#include "support/run.hpp"

#include <quadvis/vec3.hpp>

#include <charconv>
#include <sstream>
#include <string>
#include <vector>


namespace quadvis::test {

inline std::string slurp(const std::filesystem::path& p) { return read_file(p); }

/// A float as the shortest text that reads back as the same float.
inline std::string text_of(float x) {
  char buf[32];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, x).ptr);
}

/// "x,y,z" then one row per point.
inline std::string points_csv(const std::vector<Vec3f>& points) {
  std::string s = "x,y,z\n";
  for (const Vec3f& p : points) s += text_of(p.x) + "," + text_of(p.y) + "," + text_of(p.z) + "\n";
  return s;
}

/// The rows of CSV text, split at commas; `#` comment lines are left out, the header kept.
inline std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') continue;
    std::vector<std::string> fields;
    std::size_t start = 0;
    for (;;) {
      const std::size_t comma = line.find(',', start);
      fields.push_back(line.substr(start, comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    rows.push_back(std::move(fields));
  }
  return rows;
}

}  // namespace quadvis::test
