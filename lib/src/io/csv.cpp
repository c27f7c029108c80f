// CSV tables of numbers in and out (rules in quadvis/csv.hpp). Numbers go through
// std::from_chars / std::to_chars, which ignore the process locale: a user whose locale
// writes "1,5" still gets "1.5" read and written.
#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <unistd.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <optional>
#include <ostream>
#include <string>
#include <system_error>

namespace quadvis::io {

namespace {

namespace fs = std::filesystem;

std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  for (;;) {
    const std::size_t comma = line.find(',');
    fields.push_back(trim(line.substr(0, comma)));
    if (comma == std::string_view::npos) return fields;
    line.remove_prefix(comma + 1);
  }
}

/// A field as it may appear in a one-line message: at most 40 characters, control bytes as '?',
/// so a binary file given by mistake cannot garble the terminal.
std::string quoted(std::string_view field) {
  std::string s = "'";
  for (std::size_t i = 0; i < field.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(field[i]);
    s += (c < 0x20 || c == 0x7f) ? '?' : field[i];
  }
  if (field.size() > 40) s += "...";
  return s + "'";
}

/// from_chars accepts no leading '+', C's strtod does: allow one before a digit or '.'.
std::string_view without_plus(std::string_view s) {
  if (s.size() > 1 && s[0] == '+' && s[1] != '+' && s[1] != '-') s.remove_prefix(1);
  return s;
}

enum class Parse { ok, not_a_number, out_of_range };

Parse parse_double(std::string_view field, double& value) {
  const std::string_view s = without_plus(field);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value, std::chars_format::general);
  if (ec == std::errc::result_out_of_range) return Parse::out_of_range;
  if (ec != std::errc() || end != s.data() + s.size()) return Parse::not_a_number;
  return Parse::ok;
}

/// Header rule (csv.hpp): a line is a header when none of its fields reads as a number
/// (out-of-range and non-finite ones count as numbers: they are data with a problem).
bool looks_like_header(const std::vector<std::string_view>& fields) {
  for (const std::string_view f : fields) {
    double ignored = 0;
    if (parse_double(f, ignored) != Parse::not_a_number) return false;
  }
  return true;
}

std::string unquote(std::string_view name) {
  if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
  return std::string(name);
}

std::string read_whole_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open for reading");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path.string() + ": cannot read");
  return text;
}

/// Reads one data row into the table, or throws with its line.
class RowParser {
public:
  RowParser(const fs::path& path, std::size_t columns) : path_(path.string()), columns_(columns) {}

  [[noreturn]] void fail(std::size_t line, const std::string& problem) const {
    throw InputError(path_ + ":" + std::to_string(line) + ": " + problem);
  }

  void header(const std::vector<std::string_view>& fields, std::size_t line, CsvTable& table) const {
    if (fields.size() == columns_ + 1) {
      table.has_id_column = true;
    } else if (fields.size() != columns_) {
      fail(line, "header has " + std::to_string(fields.size()) + " names, expected " + std::to_string(columns_) +
                     " (or " + std::to_string(columns_ + 1) + " with a leading id)");
    }
    for (const std::string_view f : fields) table.header.push_back(unquote(f));
  }

  void row(const std::vector<std::string_view>& fields, std::size_t line, bool first, CsvTable& table) const {
    // Without a header, the first row says whether there is an id column; every later row
    // must then agree, so a row that lost a value is reported instead of re-read as id-less.
    if (first && table.header.empty() && fields.size() == columns_ + 1) table.has_id_column = true;
    const std::size_t expected = columns_ + (table.has_id_column ? 1 : 0);
    if (fields.size() != expected) {
      if (table.has_id_column)
        fail(line, "expected " + std::to_string(expected) + " fields (an id and " + std::to_string(columns_) +
                       " numbers), got " + std::to_string(fields.size()));
      fail(line, "expected " + std::to_string(columns_) + " numbers, got " + std::to_string(fields.size()));
    }
    std::size_t k = 0;
    if (table.has_id_column) {
      table.ids.push_back(id(fields[0], line));
      k = 1;
    } else {
      table.ids.push_back(static_cast<std::int64_t>(table.ids.size()));
    }
    for (; k < fields.size(); ++k) table.values.push_back(number(fields[k], k + 1, line));
    table.lines.push_back(line);
  }

private:
  std::int64_t id(std::string_view field, std::size_t line) const {
    if (field.empty()) fail(line, "field 1 (the id) is empty");
    const std::string_view s = without_plus(field);
    std::int64_t value = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
    if (ec == std::errc::result_out_of_range) fail(line, "id " + quoted(field) + " is out of range");
    if (ec != std::errc() || end != s.data() + s.size()) fail(line, "id " + quoted(field) + " is not an integer");
    return value;
  }

  double number(std::string_view field, std::size_t position, std::size_t line) const {
    if (field.empty()) fail(line, "field " + std::to_string(position) + " is empty");
    double value = 0;
    switch (parse_double(field, value)) {
      case Parse::not_a_number: fail(line, quoted(field) + " is not a number");
      case Parse::out_of_range: fail(line, quoted(field) + " is out of range");
      case Parse::ok: break;
    }
    if (!std::isfinite(value)) fail(line, "non-finite value " + quoted(field));
    // Tracing is in float: a value that would become infinite there is refused here, where
    // the line is still known.
    if (!std::isfinite(static_cast<float>(value))) fail(line, quoted(field) + " is out of range of a 32-bit float");
    return value;
  }

  std::string path_;
  std::size_t columns_;
};

}  // namespace

CsvTable read_csv(const fs::path& path, std::size_t columns) {
  std::string text = read_whole_file(path);
  // A UTF-8 byte-order mark, as spreadsheet programs write, is not part of the first field.
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);

  CsvTable table;
  table.columns = columns;
  const RowParser parser(path, columns);
  std::string_view rest = text;
  std::size_t line = 0;
  bool seen_first = false, seen_row = false;
  while (!rest.empty()) {
    ++line;
    const std::size_t nl = rest.find('\n');
    const std::string_view raw = rest.substr(0, nl);
    rest.remove_prefix(nl == std::string_view::npos ? rest.size() : nl + 1);
    const std::string_view content = trim(raw);
    if (content.empty() || content.front() == '#') continue;
    const std::vector<std::string_view> fields = split_fields(content);
    if (!seen_first) {
      seen_first = true;
      if (looks_like_header(fields)) {
        parser.header(fields, line, table);
        continue;
      }
    }
    parser.row(fields, line, !seen_row, table);
    seen_row = true;
  }
  if (table.rows() == 0) throw InputError(path.string() + ": no rows");
  return table;
}

// ------------------------------------------------------------------------------ writing

void CsvWriter::separate() {
  if (row_started_) out_.put(',');
  row_started_ = true;
}

void CsvWriter::header(std::span<const std::string> names) {
  for (const std::string& n : names) text(n);
  end_row();
}

CsvWriter& CsvWriter::number(float value) {
  separate();
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);  // shortest round-trip form
  out_.write(buf, r.ptr - buf);
  return *this;
}

CsvWriter& CsvWriter::number(double value) {
  separate();
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);
  out_.write(buf, r.ptr - buf);
  return *this;
}

CsvWriter& CsvWriter::integer(std::int64_t value) {
  separate();
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);
  out_.write(buf, r.ptr - buf);
  return *this;
}

CsvWriter& CsvWriter::text(std::string_view value) {
  separate();
  out_.write(value.data(), static_cast<std::streamsize>(value.size()));
  return *this;
}

CsvWriter& CsvWriter::empty() {
  separate();
  return *this;
}

void CsvWriter::comment(std::string_view text) {
  out_.put('#');
  out_.put(' ');
  out_.write(text.data(), static_cast<std::streamsize>(text.size()));
  out_.put('\n');
}

void CsvWriter::end_row() {
  out_.put('\n');
  row_started_ = false;
}

void write_csv(const fs::path& path, const std::function<void(CsvWriter&)>& write) {
  write_atomically(path, [&](const fs::path& tmp) {
    // A large buffer: a visibility matrix is millions of one-character fields. Declared
    // before the stream, so it outlives it when `write` throws and the stream is destroyed.
    std::vector<char> buffer(std::size_t(1) << 20);
    std::ofstream out;
    out.rdbuf()->pubsetbuf(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    out.open(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw RunError(path.string() + ": cannot open for writing");
    CsvWriter writer(out);
    write(writer);
    out.flush();
    if (!out) throw RunError(path.string() + ": cannot write (disk full?)");
    out.close();
    if (!out) throw RunError(path.string() + ": cannot write (disk full?)");
  });
}

namespace {

void check_output_path(const fs::path& path, std::span<const fs::path> inputs) {
  if (path.empty()) throw InputError("output path is empty");
  check_output_folder(path);
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (::access(folder.c_str(), W_OK | X_OK) != 0)
    throw InputError(path.string() + ": output folder " + folder.string() + " is not writable");
  std::error_code ec;
  if (!fs::exists(path, ec)) return;
  for (const fs::path& input : inputs)
    if (fs::equivalent(path, input, ec))
      throw InputError(path.string() + ": is an input of this run; choose another output file");
}

}  // namespace

void check_output_paths(std::span<const fs::path> outputs, std::span<const fs::path> inputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    check_output_path(outputs[i], inputs);
    // The folders exist (checked above), so weakly_canonical resolves them and their links;
    // should it fail anyway, the lexical comparison that remains is still a fair check.
    std::error_code ec;
    const fs::path here = fs::weakly_canonical(outputs[i], ec);
    for (std::size_t j = 0; j < i; ++j)
      if (here == fs::weakly_canonical(outputs[j], ec))
        throw InputError(outputs[i].string() + ": written twice by this run (also as " + outputs[j].string() + ")");
  }
}

fs::path sibling_path(const fs::path& output, std::string_view suffix) {
  std::string name = output.stem().string();
  name += '_';
  name += suffix;
  name += output.extension().string();
  return output.parent_path() / name;
}

}  // namespace quadvis::io
