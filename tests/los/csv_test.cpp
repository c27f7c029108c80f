// CSV tables of numbers: the header rule, comments, the id column, C-locale numbers, and every
// error message with its file and line.
#include "support/run.hpp"

#include <quadvis/csv.hpp>
#include <quadvis/error.hpp>

#include <gtest/gtest.h>

#include <cfloat>
#include <fstream>
#include <locale>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadvis {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The message read_csv throws for `text`, or "" when it reads the file.
std::string csv_error(const TempDir& dir, const std::string& text, std::size_t columns, const std::string& name = "pairs.csv") {
  const fs::path p = dir.write(name, text);
  try {
    io::read_csv(p, columns);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Csv, ReadsHeaderRowsCommentsBlankLinesAndCrlf) {
  TempDir dir;
  const fs::path p = dir.write("p.csv", "# segments\r\n\r\nx0,y0,z0\r\n  # indented comment\n1, 2.5 ,-3e2\n\n\t+4,.5,6\n");
  const io::CsvTable t = io::read_csv(p, 3);
  EXPECT_EQ(t.header, (std::vector<std::string>{"x0", "y0", "z0"}));
  EXPECT_FALSE(t.has_id_column);
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.values, (std::vector<double>{1, 2.5, -300, 4, 0.5, 6}));
  EXPECT_EQ(t.ids, (std::vector<std::int64_t>{0, 1}));
  EXPECT_EQ(t.lines, (std::vector<std::size_t>{5, 7}));
}

TEST(Csv, AFirstLineOfNumbersIsDataNotAHeader) {
  TempDir dir;
  const io::CsvTable t = io::read_csv(dir.write("p.csv", "1,2,3\n4,5,6"), 3);  // no final newline either
  EXPECT_TRUE(t.header.empty());
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.at(1, 2), 6.0);
  EXPECT_EQ(t.lines[0], 1u);
}

TEST(Csv, AFirstLineWithSomeNumbersIsADataRowWithATypoNotAHeader) {
  TempDir dir;
  const fs::path p = dir.path() / "pairs.csv";
  EXPECT_EQ(csv_error(dir, "1,2,abc\n4,5,6\n", 3), p.string() + ":1: 'abc' is not a number");
}

TEST(Csv, IdColumnFromTheHeaderOrFromTheFirstRow) {
  TempDir dir;
  const io::CsvTable a = io::read_csv(dir.write("a.csv", "id,x,y,z\n17,1,2,3\n-4,5,6,7\n"), 3);
  EXPECT_TRUE(a.has_id_column);
  EXPECT_EQ(a.ids, (std::vector<std::int64_t>{17, -4}));
  EXPECT_EQ(a.values, (std::vector<double>{1, 2, 3, 5, 6, 7}));
  const io::CsvTable b = io::read_csv(dir.write("b.csv", "9000000000,1,2,3\n+2,5,6,7\n"), 3);
  EXPECT_TRUE(b.has_id_column);
  EXPECT_EQ(b.ids, (std::vector<std::int64_t>{9000000000LL, 2}));
  EXPECT_EQ(b.at(1, 0), 5.0);
}

TEST(Csv, WrongFieldCountNamesFileAndLine) {
  TempDir dir;
  std::string text = "x0,y0,z0,x1,y1,z1\n";
  for (int line = 2; line < 17; ++line) text += line % 3 ? "0,0,0,1,1,1\n" : "# comment\n";
  text += "0,0,0,1,1\n";  // line 17
  const fs::path p = dir.path() / "pairs.csv";
  EXPECT_EQ(csv_error(dir, text, 6), p.string() + ":17: expected 6 numbers, got 5");
  EXPECT_EQ(csv_error(dir, "1,2,3\n1,2,3,4\n", 3), p.string() + ":2: expected 3 numbers, got 4");
  EXPECT_EQ(csv_error(dir, "id,x,y,z\n1,2,3\n", 3), p.string() + ":2: expected 4 fields (an id and 3 numbers), got 3");
  EXPECT_EQ(csv_error(dir, "1,2,3,4\n1,2,3\n", 3), p.string() + ":2: expected 4 fields (an id and 3 numbers), got 3");
  EXPECT_EQ(csv_error(dir, "1,2\n", 3), p.string() + ":1: expected 3 numbers, got 2");
  EXPECT_EQ(csv_error(dir, "a,b\n1,2,3\n", 3), p.string() + ":1: header has 2 names, expected 3 (or 4 with a leading id)");
}

TEST(Csv, NonNumbersEmptyFieldsAndNonFiniteValuesNameFileAndLine) {
  TempDir dir;
  const std::string p = (dir.path() / "pairs.csv").string();
  EXPECT_EQ(csv_error(dir, "x,y,z\n1,2,3\n1,abc,3\n", 3), p + ":3: 'abc' is not a number");
  EXPECT_EQ(csv_error(dir, "1,2,3 # note\n", 3), p + ":1: '3 # note' is not a number");
  EXPECT_EQ(csv_error(dir, "1,2,3\n1,,3\n", 3), p + ":2: field 2 is empty");
  EXPECT_EQ(csv_error(dir, "1,2,3\n1,nan,3\n", 3), p + ":2: non-finite value 'nan'");
  EXPECT_EQ(csv_error(dir, "1,2,3\n1,2,-inf\n", 3), p + ":2: non-finite value '-inf'");
  EXPECT_EQ(csv_error(dir, "1,2,3\nInfinity,2,3\n", 3), p + ":2: non-finite value 'Infinity'");
  EXPECT_EQ(csv_error(dir, "1,2,1e999\n", 3), p + ":1: '1e999' is out of range");
  EXPECT_EQ(csv_error(dir, "1,2,1e39\n", 3), p + ":1: '1e39' is out of range of a 32-bit float");
  EXPECT_EQ(csv_error(dir, "1,2,3,4\n1.5,2,3,4\n", 3), p + ":2: id '1.5' is not an integer");
  EXPECT_EQ(csv_error(dir, "id,x,y,z\n,2,3,4\n", 3), p + ":2: field 1 (the id) is empty");
  EXPECT_EQ(csv_error(dir, "1,2,0x10\n", 3), p + ":1: '0x10' is not a number");
  EXPECT_EQ(csv_error(dir, std::string("1,2,\x01\x02z\n"), 3), p + ":1: '??z' is not a number");
  // The largest float still reads, and so does a tiny value.
  TempDir ok;
  const io::CsvTable big = io::read_csv(ok.write("m.csv", "3.4028234e38,-3.4028234e38,1e-30\n"), 3);
  EXPECT_EQ(float(big.at(0, 0)), FLT_MAX);
  EXPECT_EQ(float(big.at(0, 1)), -FLT_MAX);
  EXPECT_EQ(big.at(0, 2), 1e-30);
}

TEST(Csv, EmptyFilesHaveNoRows) {
  TempDir dir;
  const std::string p = (dir.path() / "pairs.csv").string();
  EXPECT_EQ(csv_error(dir, "", 3), p + ": no rows");
  EXPECT_EQ(csv_error(dir, "x,y,z\n", 3), p + ": no rows");
  EXPECT_EQ(csv_error(dir, "# only a comment\n\n   \n", 3), p + ": no rows");
  EXPECT_EQ(csv_error(dir, "\xEF\xBB\xBFx,y,z\n# nothing\n", 3), p + ": no rows");
}

TEST(Csv, MissingUnreadableAndFolderInputsAreInputErrors) {
  TempDir dir;
  const fs::path missing = dir / "nope.csv";
  try {
    io::read_csv(missing, 3);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), missing.string() + ": no such file");
  }
  try {
    io::read_csv(dir.path(), 3);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), dir.path().string() + ": is a folder, not a file");
  }
}

TEST(Csv, AByteOrderMarkIsNotPartOfTheFirstName) {
  TempDir dir;
  const io::CsvTable t = io::read_csv(dir.write("p.csv", "\xEF\xBB\xBF\"id\",\"x\",\"y\",\"z\"\n3,1,2,3\n"), 3);
  EXPECT_EQ(t.header, (std::vector<std::string>{"id", "x", "y", "z"}));
  EXPECT_TRUE(t.has_id_column);
  EXPECT_EQ(t.ids[0], 3);
}

/// A locale whose decimal separator is a comma, as in much of Europe.
struct CommaDecimal : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(Csv, NumbersAreCLocaleWhateverTheGlobalLocale) {
  const std::locale previous = std::locale::global(std::locale(std::locale::classic(), new CommaDecimal));
  TempDir dir;
  const io::CsvTable t = io::read_csv(dir.write("p.csv", "1.5,2,1e3\n"), 3);
  const fs::path out = dir / "out.csv";
  io::write_csv(out, [](io::CsvWriter& w) { w.number(1.5f).number(1234567.0).integer(1234567).end_row(); });
  std::locale::global(previous);
  EXPECT_EQ(t.values, (std::vector<double>{1.5, 2, 1000}));
  EXPECT_EQ(slurp(out), "1.5,1234567,1234567\n");
}

TEST(Csv, WriterUsesTheShortestTextThatReadsBackAsTheSameFloat) {
  TempDir dir;
  const fs::path out = dir / "out.csv";
  const std::vector<float> values{0.1f, 1.0f / 3.0f, -2.5e-20f, 16777217.0f, FLT_MAX, FLT_TRUE_MIN, 0.0f};
  io::write_csv(out, [&](io::CsvWriter& w) {
    const std::vector<std::string> header{"a", "b", "c", "d", "e", "f", "g"};
    w.header(header);
    for (const float v : values) w.number(v);
    w.end_row();
    w.comment("done");
    w.empty().text("x").end_row();
  });
  const std::string text = slurp(out);
  EXPECT_EQ(text, "a,b,c,d,e,f,g\n0.1,0.33333334,-2.5e-20,16777216,3.4028235e+38,1e-45,0\n# done\n,x\n");
  const std::string first_rows = text.substr(0, text.find("# done"));
  const io::CsvTable back = io::read_csv(dir.write("back.csv", first_rows), values.size());
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(float(back.at(0, i)), values[i]) << i;
}

TEST(Csv, WriteIsAtomicAndLeavesNothingWhenTheWriterFails) {
  TempDir dir;
  const fs::path out = dir / "out.csv";
  dir.write("out.csv", "old\n");
  EXPECT_THROW(io::write_csv(out,
                             [](io::CsvWriter& w) {
                               w.integer(1).end_row();
                               throw RunError("interrupted");
                             }),
               RunError);
  EXPECT_EQ(slurp(out), "old\n");  // the previous file is untouched
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"out.csv"}));  // and no temporary is left
  EXPECT_THROW(io::write_csv(dir / "missing" / "x.csv", [](io::CsvWriter&) {}), InputError);
}

TEST(Csv, OutputPathsAreCheckedBeforeWork) {
  TempDir dir;
  const fs::path input = dir.write("in.csv", "1,2,3\n");
  const auto error = [&](std::vector<fs::path> outputs) -> std::string {
    try {
      io::check_output_paths(outputs, std::vector<fs::path>{input});
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error({dir / "a.csv", dir / "b.vtp"}), "");
  EXPECT_EQ(error({dir / "no" / "a.csv"}), (dir / "no" / "a.csv").string() + ": output folder does not exist");
  EXPECT_EQ(error({dir.path()}), dir.path().string() + ": is a folder, not a file");
  EXPECT_EQ(error({dir / "a.csv", dir / "." / "a.csv"}),
            (dir / "." / "a.csv").string() + ": written twice by this run (also as " + (dir / "a.csv").string() + ")");
  EXPECT_EQ(error({dir / "in.csv"}), (dir / "in.csv").string() + ": is an input of this run; choose another output file");
  EXPECT_EQ(io::sibling_path("dir/out.vtp", "viewpoints"), fs::path("dir/out_viewpoints.vtp"));
  EXPECT_EQ(io::sibling_path("out.vtp", "hits"), fs::path("out_hits.vtp"));
}

}  // namespace
}  // namespace quadvis
