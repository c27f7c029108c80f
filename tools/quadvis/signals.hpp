#pragma once
// SIGINT, SIGTERM, SIGHUP: an interrupted run leaves no partial or temporary file behind.

namespace quadvis::cli {

/// Installs the handler for SIGINT, SIGTERM and SIGHUP (each one not ignored when the process
/// started: `nohup` and background jobs keep theirs). On the signal it removes the temporary
/// files being written (io::remove_temporary_files), writes one line to stderr, and dies of the
/// same signal (default action, re-raised), so the parent sees what happened: a shell reports
/// status 128 + signal (130 for Ctrl-C, 143 for SIGTERM) and a script's loop stops. Outputs
/// already renamed into place are complete and stay; the unfinished one never appears.
void install_interrupt_handlers();

}  // namespace quadvis::cli
