// Outputs appear whole or not at all: every writer writes a temporary file beside its target
// and renames it into place (a rename within one folder replaces the target atomically).
//
// Interrupts: every temporary file being written is listed in a fixed table of preallocated
// slots, so that a signal handler can remove them (remove_temporary_files) without allocating or
// locking. A slot's state is one lock-free atomic: free -> filling (its path being copied in) ->
// ready (listed) -> free again once the file has been renamed or removed; a handler takes a ready
// slot over (-> cleaning) before reading its path, so it never reads a path being rewritten.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstring>
#include <memory>
#include <string>
#include <system_error>

namespace quadvis::io {

namespace {

namespace fs = std::filesystem;

// ------------------------------------------------------------------------------ the table

/// More than any run writes at once (the CLI writes at most three outputs, one at a time).
/// A temporary that finds no free slot, or whose path is longer than a slot, is still written
/// and renamed as usual; only an interrupt could then leave it behind.
constexpr std::size_t kSlots = 64;
constexpr std::size_t kSlotPathBytes = 4096;  // PATH_MAX on Linux, terminating NUL included

enum SlotState : int { kFree = 0, kFilling = 1, kReady = 2, kCleaning = 3 };

struct Slot {
  std::atomic<int> state{kFree};
  char path[kSlotPathBytes];
};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");

/// Static storage, constant-initialised: nothing to construct before a handler may read it.
Slot g_slots[kSlots];

/// Lists `tmp` (as an absolute path, so a later chdir cannot redirect the unlink) for the time
/// the object lives.
class Listed {
public:
  explicit Listed(const fs::path& tmp) {
    std::error_code ec;
    const std::string path = fs::absolute(tmp, ec).string();
    if (ec || path.size() >= kSlotPathBytes) return;
    for (Slot& s : g_slots) {
      int expected = kFree;
      if (!s.state.compare_exchange_strong(expected, kFilling, std::memory_order_acquire)) continue;
      std::memcpy(s.path, path.c_str(), path.size() + 1);
      s.state.store(kReady, std::memory_order_release);
      slot_ = &s;
      return;
    }
  }
  Listed(const Listed&) = delete;
  Listed& operator=(const Listed&) = delete;
  /// Unlists the path; call once its file is gone or renamed. A slot a handler has taken over
  /// stays taken (the process is about to die).
  ~Listed() {
    if (!slot_) return;
    int expected = kReady;
    slot_->state.compare_exchange_strong(expected, kFree, std::memory_order_release);
  }

private:
  Slot* slot_ = nullptr;
};

// ------------------------------------------------------------------------------ names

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

/// A temporary name nothing exists at. A process killed outright (SIGKILL, power loss) leaves
/// its temporary behind, and a later process that gets the same pid would pick the same name:
/// writing through that leftover (a read-only file, a folder, a symbolic link someone put there)
/// could fail or write elsewhere. So the name is claimed with O_EXCL, which fails when anything
/// is there, and the next counter is tried; the claim is then released for the writer, which
/// creates the file itself (no other live process makes names with this pid). When the folder
/// refuses the file for another reason, the name is used anyway and the writer reports its own
/// failure to create it, as it would have without this check.
fs::path unused_temporary_path_for(const fs::path& target) {
  for (int attempt = 0;; ++attempt) {
    fs::path tmp = temporary_path_for(target);
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd >= 0) {
      ::close(fd);
      ::unlink(tmp.c_str());
      return tmp;
    }
    if (errno != EEXIST) return tmp;
    if (attempt == 1000) throw RunError(target.string() + ": cannot find a free temporary name beside it");
  }
}

void remove_quietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

/// The group write_atomically defers its renames to on this thread, if any.
thread_local OutputGroup* t_group = nullptr;

}  // namespace

// ------------------------------------------------------------------------------ groups

struct OutputGroup::Pending {
  fs::path tmp, target;
  Listed listed;
  Pending(fs::path t, fs::path p) : tmp(std::move(t)), target(std::move(p)), listed(tmp) {}
};

OutputGroup::OutputGroup() : outer_(t_group) { t_group = this; }

OutputGroup::~OutputGroup() {
  t_group = outer_;
  for (const auto& p : pending_) remove_quietly(p->tmp);
}

void OutputGroup::commit() {
  t_group = outer_;
  while (!pending_.empty()) {
    const std::unique_ptr<Pending>& p = pending_.front();
    std::error_code ec;
    fs::rename(p->tmp, p->target, ec);
    if (ec)
      throw RunError(p->target.string() + ": cannot move the written file into place: " + ec.message());
    pending_.erase(pending_.begin());
  }
}

void remove_temporary_files() noexcept {
  for (Slot& s : g_slots) {
    int expected = kReady;
    if (s.state.compare_exchange_strong(expected, kCleaning, std::memory_order_acquire)) ::unlink(s.path);
  }
}

std::size_t temporary_files_being_written() noexcept {
  std::size_t n = 0;
  for (const Slot& s : g_slots) n += s.state.load(std::memory_order_acquire) == kReady ? 1 : 0;
  return n;
}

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

  // Listed before the writer creates the file, unlisted after it is renamed or removed: an
  // interrupt at any moment in between finds it. In a group, the listing lives until commit.
  auto pending = std::make_unique<OutputGroup::Pending>(unused_temporary_path_for(path), path);
  const fs::path& tmp = pending->tmp;
  try {
    write(tmp);
  } catch (...) {
    remove_quietly(tmp);
    throw;
  }
  std::error_code ec;
  if (!fs::exists(tmp, ec)) throw RunError(path.string() + ": the writer produced no file");
  if (t_group) {
    t_group->pending_.push_back(std::move(pending));
    return;
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    remove_quietly(tmp);
    throw RunError(path.string() + ": cannot move the written file into place: " + ec.message());
  }
}

}  // namespace quadvis::io
