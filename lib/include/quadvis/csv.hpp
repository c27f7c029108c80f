#pragma once
/// \file Tables of numbers in CSV, in and out (SPEC.md §Files: a header row, `#` comments,
/// numbers in C locale). Implemented in lib/src/io/csv.cpp; plain types only.
///
/// What the reader accepts:
/// - Fields are separated by commas; spaces and tabs around a field are ignored; a line may
///   end in "\r\n".
/// - Lines that are blank, or whose first non-blank character is `#`, are skipped (whole-line
///   comments only: a `#` after a number is an error, not a comment).
/// - Header rule: the first line that is not skipped is a header when *none* of its fields
///   parses as a number ("x0,y0,z0,…"), else it is the first data row. So a data row with a
///   typo ("1,2,abc,…") is reported as an error, never taken for a header.
/// - Numbers are parsed in C locale whatever the process locale is (std::from_chars): decimal
///   or exponent form, an optional leading '+' or '-'. NaN and infinities are refused, and so
///   is any value that does not fit a (finite) 32-bit float, because quadvis traces in float.
/// - Optional leading id column: present when the header has one name more than the values
///   asked for, or (without a header) when the first data row has one field more. Every row must
///   then start with an integer id (any 64-bit signed value; ids need not be unique).
///   Without an id column, a row's id is its 0-based index among the data rows.
///
/// Errors are InputError with "<file>:<line>: <problem>", e.g.
/// "pairs.csv:17: expected 6 numbers, got 5", "pairs.csv:3: 'abc' is not a number",
/// "pairs.csv:4: non-finite value 'nan'"; "pairs.csv: no rows" for a file with no data row;
/// "<file>: no such file" / "cannot open for reading" / "is a folder, not a file".

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace quadvis::io {

/// A table read by read_csv: `rows()` rows of `columns` values each (ids apart).
struct CsvTable {
  std::vector<std::string> header;   ///< the header's names (id column included), empty when there was none
  bool has_id_column = false;
  std::size_t columns = 0;           ///< values per row, the id not counted
  std::vector<std::int64_t> ids;     ///< one per row: the id column, or the row index without one
  std::vector<double> values;        ///< row-major, rows() × columns
  std::vector<std::size_t> lines;    ///< 1-based line of each row in the file, for later messages

  std::size_t rows() const { return ids.size(); }
  double at(std::size_t row, std::size_t column) const { return values[row * columns + column]; }
};

/// Reads a table of `columns` numbers per row (plus an optional id column) by the rules above.
/// Throws InputError as above; reads the whole file (inputs are small next to the work on them).
CsvTable read_csv(const std::filesystem::path& path, std::size_t columns);

/// Writes CSV text to a stream: fields in C locale, floats in their shortest text that reads
/// back as the same value (at most 9 significant digits for a float, 17 for a double).
/// Each row's fields are written with the calls below and finished by end_row().
class CsvWriter {
public:
  explicit CsvWriter(std::ostream& out) : out_(out) {}
  void header(std::span<const std::string> names);
  CsvWriter& number(float value);
  CsvWriter& number(double value);
  CsvWriter& integer(std::int64_t value);
  /// Text as is: the caller keeps commas, quotes and line breaks out of it.
  CsvWriter& text(std::string_view value);
  /// A field with nothing in it (a value that does not apply to this row).
  CsvWriter& empty();
  /// Writes a `# ...` comment line; only between rows.
  void comment(std::string_view text);
  void end_row();

private:
  void separate();
  std::ostream& out_;
  bool row_started_ = false;
};

/// Writes a CSV file atomically (write_atomically: a temporary file beside `path`, renamed on
/// success; nothing left behind on failure): `write` gets a CsvWriter on the temporary file and
/// may take as long as it likes (rows can be streamed as they are computed). Throws InputError
/// for a missing output folder, RunError when the file cannot be written.
void write_csv(const std::filesystem::path& path, const std::function<void(CsvWriter&)>& write);

// ------------------------------------------------------------------------------ output paths
// General to every output, not to CSV; here until io.hpp has them (cmd_ao.cpp has its own copy
// of the first).

/// Checks, before any work starts, what write_atomically would refuse at the end: each output
/// names a file (not a folder) in an existing, writable folder; no two outputs are the same file;
/// and none is one of `inputs` (SPEC.md: a run never touches its input).
/// Throws InputError "<output>: <problem>".
void check_output_paths(std::span<const std::filesystem::path> outputs,
                        std::span<const std::filesystem::path> inputs);

/// "<folder>/<stem>_<suffix><extension>" for "<folder>/<stem><extension>": the name of a second
/// output written beside the one the user named (OUT.vtp → OUT_viewpoints.vtp).
std::filesystem::path sibling_path(const std::filesystem::path& output, std::string_view suffix);

}  // namespace quadvis::io
