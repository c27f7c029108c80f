#include "support/run.hpp"

#include <algorithm>
#include <atomic>
#include <csignal>
#include <fstream>
#include <stdexcept>
#include <sstream>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace quadvis::test {
std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

namespace {

/// In the child between fork and exec: only async-signal-safe calls (the test process may have
/// threads). Never returns.
[[noreturn]] void exec_child(char* const* argv, const char* out, const char* err, const char* cwd,
                             long long file_size_limit, const int* ignored, std::size_t ignored_count) {
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  for (int s = 1; s < NSIG; ++s) ::sigaction(s, &dfl, nullptr);  // fails harmlessly for KILL/STOP
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  for (std::size_t i = 0; i < ignored_count; ++i) ::sigaction(ignored[i], &ign, nullptr);  // survives exec
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  if (file_size_limit >= 0) {
    const rlimit limit{static_cast<rlim_t>(file_size_limit), static_cast<rlim_t>(file_size_limit)};
    if (::setrlimit(RLIMIT_FSIZE, &limit) != 0) ::_exit(126);
    ::sigaction(SIGXFSZ, &ign, nullptr);
  }
  const int in_fd = ::open("/dev/null", O_RDONLY);
  const int out_fd = ::open(out, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int err_fd = ::open(err, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (in_fd < 0 || out_fd < 0 || err_fd < 0) ::_exit(126);
  ::dup2(in_fd, 0);
  ::dup2(out_fd, 1);
  ::dup2(err_fd, 2);
  if (cwd[0] != '\0' && ::chdir(cwd) != 0) ::_exit(126);
  ::execve(argv[0], argv, environ);
  ::_exit(127);
}

}  // namespace

Process::Process(const std::vector<std::string>& args, const RunOptions& options) {
  static std::atomic<int> counter{0};
  const auto tmp = std::filesystem::temp_directory_path();
  const std::string tag = std::to_string(::getpid()) + "-" + std::to_string(counter++);
  out_path_ = tmp / ("quadvis-test-out-" + tag);
  err_path_ = tmp / ("quadvis-test-err-" + tag);
  std::vector<std::string> argv_s = options.launcher;
  argv_s.push_back(QUADVIS_BINARY);
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string cwd = options.cwd.string();
  pid_ = ::fork();
  if (pid_ < 0) throw std::runtime_error("cannot start " + argv_s[0]);
  if (pid_ == 0) exec_child(argv.data(), out_path_.c_str(), err_path_.c_str(), cwd.c_str(), options.file_size_limit,
                            options.ignored_signals.data(), options.ignored_signals.size());
}

Process::~Process() {
  if (waited_ || pid_ <= 0) return;
  ::kill(pid_, SIGKILL);
  (void)wait();
}

void Process::send(int sig) const { ::kill(pid_, sig); }

bool Process::running() const {
  siginfo_t info{};
  return ::waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == 0;
}

RunResult Process::wait() {
  int status = 0;
  rusage usage{};
  ::wait4(pid_, &status, 0, &usage);
  waited_ = true;
  RunResult r;
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  r.peak_kib = usage.ru_maxrss;
  r.out = read_file(out_path_);
  r.err = read_file(err_path_);
  std::error_code ec;
  std::filesystem::remove(out_path_, ec);
  std::filesystem::remove(err_path_, ec);
  return r;
}

RunResult run_quadvis(const std::vector<std::string>& args, const RunOptions& options) {
  return Process(args, options).wait();
}

RunResult run_quadvis(const std::vector<std::string>& args, const std::filesystem::path& cwd) {
  RunOptions options;
  options.cwd = cwd;
  return run_quadvis(args, options);
}

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = std::filesystem::temp_directory_path() /
          ("quadvis-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::filesystem::path TempDir::write(const std::string& name, const std::string& text) const {
  const auto p = path_ / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

std::vector<std::string> TempDir::files() const {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(path_)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::filesystem::path data_file(const std::string& name) {
  return std::filesystem::path(QUADVIS_SOURCE_DIR) / "data" / name;
}

}  // namespace quadvis::test
