// Outputs appear whole or not at all: every writer writes a temporary file beside its target
// and renames it into place (a rename within one folder replaces the target atomically).
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <unistd.h>

#include <atomic>
#include <cstddef>
#include <string>
#include <system_error>

namespace quadvis::io {

namespace {

namespace fs = std::filesystem;

/// ".<stem>.tmp-<pid>-<counter><extension>" in the target's folder: hidden, unique per process
/// and per call (threads may write several outputs at once), on the same file system as the
/// target so the rename cannot turn into a copy, and ending in the target's extension because
/// some writers (OpenMesh) choose the format from it.
/// The stem is shortened when needed, so that a target whose own name is within the file
/// system's limit does not fail for its temporary's longer one.
fs::path temporary_path_for(const fs::path& target) {
  static std::atomic<unsigned long> counter{0};
  constexpr std::size_t kMaxName = 255;  // NAME_MAX on Linux file systems
  // Appended piece by piece: g++ 12 -O3 gives a false -Wrestrict on `"." + string + ...` chains.
  std::string suffix = ".tmp-";
  suffix += std::to_string(::getpid());
  suffix += '-';
  suffix += std::to_string(counter.fetch_add(1));
  suffix += target.extension().string();
  std::string name = ".";
  const std::string stem = target.stem().string();
  const std::size_t room = kMaxName > suffix.size() + 1 ? kMaxName - suffix.size() - 1 : 1;
  name += stem.substr(0, room);
  name += suffix;
  return target.parent_path() / name;
}

void remove_quietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

}  // namespace

void check_output_folder(const fs::path& path) {
  if (path.filename().empty()) throw InputError(path.string() + ": output path names a folder, not a file");
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code ec;
  const fs::file_status status = fs::status(folder, ec);
  if (!fs::exists(status)) throw InputError(path.string() + ": output folder does not exist");
  if (!fs::is_directory(status)) throw InputError(path.string() + ": " + folder.string() + " is not a folder");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a file");
}

void write_atomically(const fs::path& path, const std::function<void(const fs::path& tmp)>& write) {
  check_output_folder(path);

  const fs::path tmp = temporary_path_for(path);
  try {
    write(tmp);
  } catch (...) {
    remove_quietly(tmp);
    throw;
  }
  std::error_code ec;
  if (!fs::exists(tmp, ec)) throw RunError(path.string() + ": the writer produced no file");
  fs::rename(tmp, path, ec);
  if (ec) {
    remove_quietly(tmp);
    throw RunError(path.string() + ": cannot move the written file into place: " + ec.message());
  }
}

}  // namespace quadvis::io
