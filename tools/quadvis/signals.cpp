// The interrupt handler (signals.hpp). Only async-signal-safe calls in it: unlink(2) through
// io::remove_temporary_files, write(2), sigaction/raise.
#include "signals.hpp"

#include <quadvis/io.hpp>

#include <signal.h>
#include <unistd.h>

#include <cstring>

namespace quadvis::cli {
namespace {

/// Whether stderr is a terminal, found once before any signal: isatty() is not on the list of
/// async-signal-safe functions. On a terminal the message starts on a fresh line (after ^C and
/// the progress bar).
bool g_stderr_is_terminal = false;

template <std::size_t N>
void say(const char (&text)[N]) {
  const char* p = text;
  std::size_t left = N - 1;
  if (!g_stderr_is_terminal) {  // drop the leading newline
    ++p;
    --left;
  }
  while (left > 0) {
    const ssize_t n = ::write(STDERR_FILENO, p, left);
    if (n <= 0) return;
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

void on_interrupt(int sig) {
  io::remove_temporary_files();
  switch (sig) {
    case SIGINT: say("\nquadvis: interrupted (SIGINT); unfinished output removed\n"); break;
    case SIGTERM: say("\nquadvis: terminated (SIGTERM); unfinished output removed\n"); break;
    default: say("\nquadvis: hung up (SIGHUP); unfinished output removed\n"); break;
  }
  // SA_RESETHAND has restored the default action; the signal is blocked until this handler
  // returns, and is then delivered again: the process dies of it.
  ::raise(sig);
}

}  // namespace

void install_interrupt_handlers() {
  g_stderr_is_terminal = ::isatty(STDERR_FILENO) == 1;
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  // While one is handled the others wait: one cleanup, one message.
  for (const int s : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&action.sa_mask, s);
  action.sa_flags = SA_RESETHAND;  // the handler runs once; then the default action (death) applies
  for (const int s : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(s, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    ::sigaction(s, &action, nullptr);
  }
}

}  // namespace quadvis::cli
