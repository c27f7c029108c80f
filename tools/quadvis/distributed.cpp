// Distributed runs over MPI (distributed.hpp). Without MPI (QUADVIS_HAVE_MPI undefined) every
// function is the one-rank case.
#include "distributed.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#ifdef QUADVIS_HAVE_MPI
#include <mpi.h>
#endif

namespace quadvis::cli::dist {
namespace {

int g_rank = 0;
int g_size = 1;
bool g_mpi = false;         // MPI_Init was called
bool g_failure_seen = false;  // an exchange has reported a failure: finish() exchanges no more
int g_failed_status = 0;      // the status of the first failed rank (by rank order)
int g_root_status = 0;        // rank 0's status in the exchange that saw a failure

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// mpirun (Open MPI, or a PMI/PMIx launcher) says so in the environment of the ranks it starts.
bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(v)) return true;
  return false;
}

#ifdef QUADVIS_HAVE_MPI
/// Waits for a nonblocking request, sleeping between polls: a rank waiting for rank 0 to build
/// the tree, or for the others to finish their chunks, must not spin on a core they need.
void wait_sleeping(MPI_Request& request) {
  auto pause = std::chrono::microseconds(20);
  for (;;) {
    int done = 0;
    MPI_Test(&request, &done, MPI_STATUS_IGNORE);
    if (done) return;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::microseconds(2000));
  }
}

/// Every rank's status; the first nonzero by rank order, or 0.
int exchange(int status) {
  std::vector<int> all(std::size_t(g_size), 0);
  MPI_Request request;
  MPI_Iallgather(&status, 1, MPI_INT, all.data(), 1, MPI_INT, MPI_COMM_WORLD, &request);
  wait_sleeping(request);
  g_root_status = all[0];
  for (const int s : all)
    if (s != 0) {
      g_failure_seen = true;
      if (g_failed_status == 0) g_failed_status = s;
      return s;
    }
  return 0;
}

/// MPI counts are int: large arrays go in pieces of at most 2^30 elements.
template <class T, class Op>
void in_pieces(std::span<T> data, Op op) {
  constexpr std::size_t kPiece = std::size_t(1) << 30;
  for (std::size_t at = 0; at < data.size(); at += kPiece) op(data.data() + at, int(std::min(kPiece, data.size() - at)));
}

template <class T>
void reduce(std::span<T> data, MPI_Datatype type, MPI_Op op, bool everyone) {
  checkpoint();
  in_pieces(data, [&](T* p, int n) {
    if (everyone) MPI_Allreduce(MPI_IN_PLACE, p, n, type, op, MPI_COMM_WORLD);
    else if (g_rank == 0) MPI_Reduce(MPI_IN_PLACE, p, n, type, op, 0, MPI_COMM_WORLD);
    else MPI_Reduce(p, nullptr, n, type, op, 0, MPI_COMM_WORLD);
  });
}
#endif

}  // namespace

void init(int& argc, char**& argv) {
#ifdef QUADVIS_HAVE_MPI
  if (!launched_by_mpirun()) return;
  int provided = 0;
  // Only the main thread calls MPI; TBB's workers trace.
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  g_mpi = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
#else
  (void)argc;
  (void)argv;
  (void)launched_by_mpirun;
#endif
}

int rank() { return g_rank; }

std::vector<MemoryRoom> memory_room_per_rank() {
  std::vector<MemoryRoom> room = memory_room();
  // Open MPI says how many ranks it started on this machine (other launchers: MPI_LOCALNRANKS).
  std::uint64_t local = 1;
  for (const char* v : {"OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS"})
    if (const char* s = std::getenv(v); s && g_mpi) {
      local = std::max<std::uint64_t>(1, std::strtoull(s, nullptr, 10));
      break;
    }
  if (local > 1)
    for (MemoryRoom& r : room)
      if (!r.address_space) {
        r.bytes /= local;
        r.source += ", shared by the " + std::to_string(local) + " ranks on this machine";
      }
  return room;
}

std::string workers_text(int threads) {
  const std::string t = std::to_string(threads) + (threads == 1 ? " thread" : " threads");
  return distributed() ? std::to_string(g_size) + " ranks x " + t : t;
}
int size() { return g_size; }

void checkpoint() {
#ifdef QUADVIS_HAVE_MPI
  if (!g_mpi) return;
  if (const int s = exchange(0)) throw PeerFailed{s};
#endif
}

bool report_failure(int status) {
#ifdef QUADVIS_HAVE_MPI
  if (g_mpi && !g_failure_seen) exchange(status);
#else
  (void)status;
#endif
  return g_rank == 0 || g_root_status == 0;
}

int finish(int status) {
#ifdef QUADVIS_HAVE_MPI
  if (!g_mpi) return status;
  int result = status;
  if (!g_failure_seen) result = exchange(status);
  else if (status == 0) result = g_failed_status;
  MPI_Finalize();
  g_mpi = false;
  return result;
#else
  return status;
#endif
}

std::unique_ptr<Qbvh> rank_tree(const Mesh& mesh, double& build_seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  auto tree = Qbvh::build(mesh);
  release_build_memory();  // one build per run: nothing to keep for a next one
  build_seconds = seconds_since(t0);
  checkpoint();  // a rank that could not read the mesh or build stops the others here
  return tree;
}

std::vector<Share> for_each_chunk(std::size_t items, const std::function<void(std::size_t, std::size_t)>& work) {
  Share mine;
  const auto timed = [&](std::size_t first, std::size_t count) {
    const auto t = std::chrono::steady_clock::now();
    work(first, count);
    mine.busy_seconds += seconds_since(t);
    mine.items += count;
    ++mine.chunks;
  };
  if (!distributed()) {
    if (items) timed(0, items);
    return {mine};
  }
#ifdef QUADVIS_HAVE_MPI
  // About 16 chunks per rank: enough for the fast ones to take over the slow ones' share, few
  // enough that a chunk keeps a rank's threads busy (the counter costs a round trip per chunk).
  const std::size_t per = std::max<std::size_t>(1, (items + 16 * std::size_t(g_size) - 1) / (16 * std::size_t(g_size)));
  const std::uint64_t chunks = (items + per - 1) / per;
  checkpoint();
  std::uint64_t* counter = nullptr;
  MPI_Win win;
  MPI_Win_allocate(g_rank == 0 ? MPI_Aint(sizeof(std::uint64_t)) : 0, sizeof(std::uint64_t), MPI_INFO_NULL,
                   MPI_COMM_WORLD, &counter, &win);
  if (g_rank == 0) *counter = 0;
  MPI_Win_fence(0, win);  // the counter is 0 before anyone takes a chunk
  MPI_Win_lock_all(0, win);
  try {
    for (;;) {
      const std::uint64_t one = 1;
      std::uint64_t chunk = 0;
      MPI_Fetch_and_op(&one, &chunk, MPI_UINT64_T, 0, 0, MPI_SUM, win);
      MPI_Win_flush(0, win);
      if (chunk >= chunks) break;
      const std::size_t first = std::size_t(chunk) * per;
      timed(first, std::min(per, items - first));
    }
  } catch (...) {
    MPI_Win_unlock_all(win);
    throw;  // the window is left to MPI_Finalize: the others meet this failure at their checkpoint
  }
  MPI_Win_unlock_all(win);
  checkpoint();
  MPI_Win_free(&win);
  const double sent[3] = {double(mine.chunks), double(mine.items), mine.busy_seconds};
  std::vector<double> got(g_rank == 0 ? 3 * std::size_t(g_size) : 0);
  MPI_Gather(sent, 3, MPI_DOUBLE, got.data(), 3, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (g_rank != 0) return {mine};
  std::vector<Share> all(static_cast<std::size_t>(g_size));
  for (std::size_t r = 0; r < all.size(); ++r)
    all[r] = {std::uint64_t(got[3 * r]), std::uint64_t(got[3 * r + 1]), got[3 * r + 2]};
  return all;
#else
  return {mine};
#endif
}

nlohmann::json shares_json(const std::vector<Share>& shares) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t r = 0; r < shares.size(); ++r)
    out.push_back({{"rank", r}, {"chunks", shares[r].chunks}, {"items", shares[r].items},
                   {"busy_seconds", shares[r].busy_seconds}});
  return out;
}

void write_pieces(const std::filesystem::path& out, const io::PolyData& whole, const std::function<void()>& root_also) {
  io::OutputGroup written_together;
  const io::PolyData piece = io::polydata_piece(whole, std::size_t(g_rank), std::size_t(g_size));
  io::write_vtp(io::piece_path(out, std::size_t(g_rank)), piece);
  checkpoint();  // every piece written (as a temporary file)
  if (g_rank == 0) {
    io::write_pvtp(out, piece, std::size_t(g_size));
    if (root_also) root_also();
  }
  checkpoint();
  written_together.commit();
}

#ifdef QUADVIS_HAVE_MPI
#define QUADVIS_REDUCE(type, op) \
  if (distributed()) reduce(data, type, op, everyone)
#else
#define QUADVIS_REDUCE(type, op) (void)data, (void)everyone
#endif
void merge(std::span<std::uint32_t> data, bool everyone) { QUADVIS_REDUCE(MPI_UINT32_T, MPI_BOR); }
void merge(std::span<std::uint8_t> data, bool everyone) { QUADVIS_REDUCE(MPI_UINT8_T, MPI_BOR); }
void sum(std::span<std::uint64_t> data, bool everyone) { QUADVIS_REDUCE(MPI_UINT64_T, MPI_SUM); }
void sum(std::span<std::int32_t> data, bool everyone) { QUADVIS_REDUCE(MPI_INT32_T, MPI_SUM); }
#undef QUADVIS_REDUCE

}  // namespace quadvis::cli::dist
