#pragma once
// Private to openmesh_import.cpp: the file under import as bytes, the errors it raises, and a
// cursor over text that reads tokens the way OpenMesh's readers (iostream >>) split them.
// No OpenMesh type here: the pre-checks that use this must not depend on the reader they check.

#include <quadvis/error.hpp>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace quadvis::io::detail {

/// Throws InputError "<file>: <problem>".
[[noreturn]] inline void fail(const std::filesystem::path& file, std::string_view problem) {
  throw InputError(file.string() + ": " + std::string(problem));
}

/// Throws InputError "<file>:<line>: <problem>" (line counted from 1).
[[noreturn]] inline void fail_at(const std::filesystem::path& file, std::size_t line, std::string_view problem) {
  throw InputError(file.string() + ":" + std::to_string(line) + ": " + std::string(problem));
}

/// A token quoted for a message, cut short so a binary blob never floods the terminal.
inline std::string quote_token(std::string_view token) {
  constexpr std::size_t kMax = 24;
  std::string s = "'";
  for (const char c : token.substr(0, kMax)) s += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
  if (token.size() > kMax) s += "...";
  return s + "'";
}

/// The whole file, memory-mapped read-only. The pre-checks read every byte once and the
/// reader reads the file again through its own stream; mapping avoids a third copy in memory.
class MappedFile {
public:
  /// Opens `file`; throws InputError naming why it cannot be read.
  explicit MappedFile(const std::filesystem::path& file) {
    std::error_code ec;
    const auto status = std::filesystem::status(file, ec);
    if (!std::filesystem::exists(status)) fail(file, "no such file");
    if (std::filesystem::is_directory(status)) fail(file, "is a directory, not a mesh file");
    if (!std::filesystem::is_regular_file(status)) fail(file, "not a regular file");
    fd_ = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) {
      const int err = errno;
      fail(file, err == EACCES ? std::string("cannot be read (permission denied)")
                               : "cannot be opened (" + std::string(std::strerror(err)) + ")");
    }
    struct stat st {};
    if (::fstat(fd_, &st) != 0) fail(file, "cannot be read (" + std::string(std::strerror(errno)) + ")");
    size_ = static_cast<std::size_t>(st.st_size);
    if (size_ == 0) return;  // mmap refuses length 0; an empty file is reported by the caller
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd_, 0);
    if (p == MAP_FAILED) fail(file, "cannot be read (" + std::string(std::strerror(errno)) + ")");
    data_ = static_cast<const char*>(p);
    // A read error on a mapped page would arrive as SIGBUS; reading it through read() once
    // would be safer but doubles the I/O. Local files do not fail that way in practice.
    ::madvise(p, size_, MADV_SEQUENTIAL);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile() {
    if (data_) ::munmap(const_cast<char*>(data_), size_);
    if (fd_ >= 0) ::close(fd_);
  }

  const char* data() const { return data_; }
  std::size_t size() const { return size_; }
  std::string_view bytes() const { return {data_, size_}; }

private:
  int fd_ = -1;
  const char* data_ = nullptr;
  std::size_t size_ = 0;
};

/// Whitespace as iostream's >> skips it in the C locale.
constexpr bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

/// Reads whitespace-separated tokens and whole lines, counting lines for messages.
class TextCursor {
public:
  TextCursor(const char* begin, const char* end) : p_(begin), end_(end) {}

  /// Next token, skipping any whitespace (newlines included) before it; empty at the end.
  std::string_view token() {
    while (p_ < end_ && is_space(*p_)) advance();
    const char* start = p_;
    while (p_ < end_ && !is_space(*p_)) ++p_;
    token_line_ = line_;
    return {start, static_cast<std::size_t>(p_ - start)};
  }
  /// Line of the last token returned (1-based).
  std::size_t token_line() const { return token_line_; }
  /// Current line (1-based).
  std::size_t line() const { return line_; }

  /// Skips the rest of the current line and its newline (as std::getline does).
  void skip_line() {
    while (p_ < end_ && *p_ != '\n') ++p_;
    if (p_ < end_) advance();
  }
  /// The rest of the current line, without its newline; moves past the newline.
  std::string_view rest_of_line() {
    const char* start = p_;
    while (p_ < end_ && *p_ != '\n') ++p_;
    std::string_view s{start, static_cast<std::size_t>(p_ - start)};
    if (p_ < end_) advance();
    return s;
  }
  /// True when only blanks remain before the end of the current line (or of the text).
  bool line_is_blank_from_here() const {
    for (const char* q = p_; q < end_ && *q != '\n'; ++q)
      if (!is_space(*q)) return false;
    return true;
  }
  bool at_end() const { return p_ >= end_; }
  const char* position() const { return p_; }

private:
  void advance() {
    if (*p_ == '\n') ++line_;
    ++p_;
  }
  const char* p_;
  const char* end_;
  std::size_t line_ = 1;
  std::size_t token_line_ = 1;
};

/// The characters of a number token from_chars accepts: iostream also takes one leading '+'.
inline std::string_view without_plus(std::string_view s) {
  return (s.size() > 1 && s[0] == '+' && s[1] != '-' && s[1] != '+') ? s.substr(1) : s;
}

/// How a token read as a float coordinate turned out.
enum class FloatToken { ok, not_a_number, non_finite };

/// For a number token out of a type's range: true when it is too small (underflow), false when
/// too large. Long double first; beyond even its range, the exponent's sign decides.
inline bool underflows(std::string_view s) {
  long double wide = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), wide);
  if (ec == std::errc() && end == s.data() + s.size()) return std::fabs(wide) < 1;
  const std::size_t e = s.find_last_of("eE");
  return e != std::string_view::npos && e + 1 < s.size() && s[e + 1] == '-';
}

/// Parses a whole token as float the way iostream >> float would round it (both are correctly
/// rounded). iostream fails on nan/inf and on values beyond float range (OpenMesh then goes on
/// with stale values), so those are reported as non-finite; values too small for float read as
/// (signed) zero, as iostream does.
inline FloatToken parse_float(std::string_view token, float& value) {
  const std::string_view s = without_plus(token);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (end != s.data() + s.size()) return FloatToken::not_a_number;
  if (ec == std::errc::result_out_of_range) {
    if (!underflows(s)) return FloatToken::non_finite;
    value = s[0] == '-' ? -0.0f : 0.0f;
    return FloatToken::ok;
  }
  if (ec != std::errc()) return FloatToken::not_a_number;
  return std::isfinite(value) ? FloatToken::ok : FloatToken::non_finite;
}

/// Parses a whole token as double, then narrows to float (OBJ's reader reads doubles).
inline FloatToken parse_double_as_float(std::string_view token, float& value) {
  const std::string_view s = without_plus(token);
  double wide = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), wide);
  if (end != s.data() + s.size() || (ec != std::errc() && ec != std::errc::result_out_of_range))
    return FloatToken::not_a_number;
  if (ec == std::errc::result_out_of_range) {
    if (!underflows(s)) return FloatToken::non_finite;  // iostream fails: OpenMesh skips the line
    wide = s[0] == '-' ? -0.0 : 0.0;
  }
  if (!std::isfinite(wide) || std::fabs(wide) > 3.4028234663852886e38) return FloatToken::non_finite;
  value = static_cast<float>(wide);
  return FloatToken::ok;
}

/// Parses a whole token as a (possibly signed) integer; false when it is not one.
inline bool parse_integer(std::string_view token, std::int64_t& value) {
  const std::string_view s = without_plus(token);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  return ec == std::errc() && end == s.data() + s.size() && !s.empty();
}

}  // namespace quadvis::io::detail
