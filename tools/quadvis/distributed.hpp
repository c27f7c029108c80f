#pragma once
// Runs under `mpirun -n R quadvis ao|los|visibility …`: R processes (ranks) share one job.
//
// How a distributed run goes (README, "Distributed runs"):
// - every rank reads the mesh and builds the tree itself, at the same time (the builder is
//   deterministic: every rank traces the same tree). Measured against rank 0 building and
//   sending its tree as a .qbvh image (README, "Distributed runs"): sending only adds the
//   transfer and the check to rank 0's build. With --bvh every rank maps the same file: one
//   copy in the page cache per machine;
// - the work (vertices, segments, observers) is cut into chunks handed out on demand from a
//   counter on rank 0 (MPI_Fetch_and_op): a rank whose chunks are cheap takes more of them, so
//   the split follows the cost, not the count;
// - the results come back to rank 0 by a bitwise-OR reduction of their bit patterns (each slot
//   is computed by exactly one rank and zero on the others), so rank 0 writes the very bytes a
//   single process writes; with a .pvtp output every rank receives everything and writes its
//   own piece.
//
// Errors: every rank runs the same steps; before each collective step the ranks agree that all
// are well (checkpoint). A rank that fails prints its message — unless rank 0 failed too, whose
// message stands for all (a bad input fails every rank the same way) — and every rank exits
// with the failing status. Launched without mpirun, or built without MPI, this is one rank and
// every function here is a no-op or a plain loop.
#include <quadvis/bvh.hpp>
#include <quadvis/io.hpp>
#include <quadvis/memory.hpp>
#include <quadvis/mesh.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace quadvis::cli::dist {

/// Starts MPI when the process was launched by mpirun (its environment says so), else nothing.
void init(int& argc, char**& argv);
/// The end of a run: a last checkpoint with `status` (0: this rank succeeded), then MPI_Finalize.
/// Returns the run's exit status: `status`, or another rank's failure.
int finish(int status);
/// A rank's failure: tells the others and says whether this rank should print its message
/// (false when rank 0 failed too and this is not rank 0). Then call finish(status).
bool report_failure(int status);

int rank();
int size();
inline bool root() { return rank() == 0; }
inline bool distributed() { return size() > 1; }

/// "2 threads", or under mpirun "3 ranks x 2 threads" (each rank's): for the commands' summaries.
std::string workers_text(int threads_per_rank);

/// memory_room() (memory.hpp) for one rank: the machine-wide bounds (MemAvailable, a cgroup's
/// limit) divided between the ranks mpirun started on this machine, which all read their mesh
/// and build their tree at the same time; the per-process limits (RLIMIT_AS, RLIMIT_DATA) as
/// they are.
std::vector<MemoryRoom> memory_room_per_rank();

/// Thrown on the ranks that did not fail when another did; main exits with `status`, silently.
struct PeerFailed {
  int status;
};
/// Every rank calls it at the same point of the run: throws PeerFailed when another rank failed.
void checkpoint();

/// The tree for `mesh`, built by each rank for itself (see above), then a checkpoint.
std::unique_ptr<Qbvh> rank_tree(const Mesh& mesh, double& build_seconds);

/// What one rank did in for_each_chunk.
struct Share {
  std::uint64_t chunks = 0, items = 0;
  double busy_seconds = 0;  ///< in work()
};
/// work(first, count) over chunks of [0, items), each chunk on exactly one rank, handed out on
/// demand. One rank: a single call work(0, items). Returns every rank's share on rank 0 (in rank
/// order; the others get their own only): the measure of how well the split followed the cost.
std::vector<Share> for_each_chunk(std::size_t items, const std::function<void(std::size_t first, std::size_t count)>& work);

/// The shares as JSON: [{"rank", "chunks", "items", "busy_seconds"}, …] (the commands' --json "ranks_work").
nlohmann::json shares_json(const std::vector<Share>& shares);

/// OUT.pvtp (every rank calls it, with the whole result): each rank writes its piece
/// OUT_<rank>.vtp (io::polydata_piece), rank 0 the index and whatever `root_also` writes (a
/// sibling file); once every rank has written, all replace the old files together.
void write_pieces(const std::filesystem::path& out, const io::PolyData& whole, const std::function<void()>& root_also = {});

/// Bitwise OR of `data` across ranks, into rank 0's copy (`everyone`: into every rank's). Each
/// slot is written by one rank and zero on the others, so the OR is that rank's value, bit for bit.
void merge(std::span<std::uint32_t> data, bool everyone = false);
void merge(std::span<std::uint8_t> data, bool everyone = false);
/// Sum across ranks, into rank 0's copy (`everyone`: every rank's).
void sum(std::span<std::uint64_t> data, bool everyone = false);
void sum(std::span<std::int32_t> data, bool everyone = false);

}  // namespace quadvis::cli::dist
