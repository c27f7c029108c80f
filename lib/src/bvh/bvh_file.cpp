// The .qbvh file: a built quad-BVH saved and loaded without rebuilding. The format and the order
// of the checks are described in quadvis/bvh_file.hpp; this file is the only place that knows
// the byte layout. Nothing read from a file is used before it has been checked: first the fixed
// header against the file's size, then both checksums, then the mesh, then the whole structure,
// and only then are the kernels given pointers into the mapping.
#include "bvh/qbvh_impl.hpp"

#include <quadvis/bvh_file.hpp>
#include <quadvis/error.hpp>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <string_view>
#include <vector>

namespace quadvis {

static_assert(std::numeric_limits<float>::is_iec559, "the format stores IEEE-754 floats");
static_assert(sizeof(Vec3f) == 12 && sizeof(Triangle) == 12, "the fingerprint hashes positions and triangles as stored");
static_assert(alignof(bvh::WideNode4) == 64 && alignof(bvh::Tri4) == 16);

// ================================================================================= xxHash64

namespace bvh {
namespace {

constexpr std::uint64_t kP1 = 0x9E3779B185EBCA87ull;
constexpr std::uint64_t kP2 = 0xC2B2AE3D27D4EB4Full;
constexpr std::uint64_t kP3 = 0x165667B19E3779F9ull;
constexpr std::uint64_t kP4 = 0x85EBCA77C2B2AE63ull;
constexpr std::uint64_t kP5 = 0x27D4EB2F165667C5ull;

inline std::uint64_t read64(const unsigned char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
  return v;
}
inline std::uint32_t read32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap32(v);
  return v;
}
inline std::uint64_t round(std::uint64_t acc, std::uint64_t input) {
  acc += input * kP2;
  acc = std::rotl(acc, 31);
  return acc * kP1;
}
inline std::uint64_t merge_round(std::uint64_t acc, std::uint64_t v) {
  acc ^= round(0, v);
  return acc * kP1 + kP4;
}

}  // namespace

XxHash64::XxHash64(std::uint64_t seed) : v_{seed + kP1 + kP2, seed + kP2, seed, seed - kP1}, seed_(seed), buffer_{} {}

void XxHash64::update(const void* data, std::size_t bytes) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  total_ += bytes;
  if (buffered_ + bytes < 32) {
    if (bytes) std::memcpy(buffer_ + buffered_, p, bytes);
    buffered_ += bytes;
    return;
  }
  if (buffered_) {
    const std::size_t fill = 32 - buffered_;
    std::memcpy(buffer_ + buffered_, p, fill);
    for (int i = 0; i < 4; ++i) v_[i] = round(v_[i], read64(buffer_ + 8 * i));
    p += fill;
    bytes -= fill;
    buffered_ = 0;
  }
  std::uint64_t v0 = v_[0], v1 = v_[1], v2 = v_[2], v3 = v_[3];
  for (; bytes >= 32; p += 32, bytes -= 32) {
    v0 = round(v0, read64(p));
    v1 = round(v1, read64(p + 8));
    v2 = round(v2, read64(p + 16));
    v3 = round(v3, read64(p + 24));
  }
  v_[0] = v0, v_[1] = v1, v_[2] = v2, v_[3] = v3;
  if (bytes) std::memcpy(buffer_, p, bytes);
  buffered_ = bytes;
}

std::uint64_t XxHash64::digest() const {
  std::uint64_t h;
  if (total_ >= 32) {
    h = std::rotl(v_[0], 1) + std::rotl(v_[1], 7) + std::rotl(v_[2], 12) + std::rotl(v_[3], 18);
    for (const std::uint64_t v : v_) h = merge_round(h, v);
  } else {
    h = seed_ + kP5;
  }
  h += total_;
  const unsigned char* p = buffer_;
  std::size_t n = buffered_;
  for (; n >= 8; p += 8, n -= 8) {
    h ^= round(0, read64(p));
    h = std::rotl(h, 27) * kP1 + kP4;
  }
  if (n >= 4) {
    h ^= std::uint64_t(read32(p)) * kP1;
    h = std::rotl(h, 23) * kP2 + kP3;
    p += 4;
    n -= 4;
  }
  for (; n > 0; ++p, --n) {
    h ^= std::uint64_t(*p) * kP5;
    h = std::rotl(h, 11) * kP1;
  }
  h ^= h >> 33;
  h *= kP2;
  h ^= h >> 29;
  h *= kP3;
  h ^= h >> 32;
  return h;
}

std::uint64_t XxHash64::of(const void* data, std::size_t bytes, std::uint64_t seed) {
  XxHash64 h(seed);
  h.update(data, bytes);
  return h.digest();
}

}  // namespace bvh

// ================================================================================= the layout

namespace {

namespace fs = std::filesystem;
using bvh::Tri4;
using bvh::WideNode4;

constexpr char kSignature[8] = {'Q', 'V', 'B', 'V', 'H', '\0', '\r', '\n'};
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kHeaderBytes = 128;
constexpr std::size_t kSectionAlign = 64;
constexpr std::size_t kHeaderChecksumCovers = 120;

/// The fixed header, as it lies in the file (host order; files are refused on a host whose
/// byte order differs, by the byte-order mark).
struct Header {
  char signature[8];
  std::uint32_t byte_order;
  std::uint32_t version;
  std::uint32_t header_bytes;
  std::uint16_t node_bytes;
  std::uint16_t block_bytes;
  std::uint16_t section_align;
  std::uint16_t reserved0;
  std::uint32_t max_leaf_size;
  std::uint32_t bins;
  std::uint32_t reserved1;
  std::uint64_t mesh_triangles;
  std::uint64_t mesh_vertices;
  std::uint64_t mesh_fingerprint;
  std::uint64_t tree_triangles;
  std::uint64_t nodes_offset;
  std::uint64_t node_count;
  std::uint64_t blocks_offset;
  std::uint64_t block_count;
  std::uint64_t file_bytes;
  std::uint64_t payload_checksum;
  std::uint64_t header_checksum;
};
static_assert(sizeof(Header) == kHeaderBytes);
static_assert(offsetof(Header, max_leaf_size) == 28 && offsetof(Header, mesh_triangles) == 40 &&
              offsetof(Header, nodes_offset) == 72 && offsetof(Header, payload_checksum) == 112 &&
              offsetof(Header, header_checksum) == kHeaderChecksumCovers);

constexpr std::uint64_t align_up(std::uint64_t x) { return (x + kSectionAlign - 1) / kSectionAlign * kSectionAlign; }

[[noreturn]] void fail(const fs::path& file, std::string_view problem) {
  throw InputError(file.string() + ": " + std::string(problem));
}

const char* kRebuild = "; rebuild it with `quadvis build`";

// ================================================================================= reading

/// The file's bytes: mapped read-only, or (when the file system cannot map it) read into a
/// 64-byte-aligned buffer. `keep` owns them.
struct FileBytes {
  const unsigned char* data = nullptr;
  std::size_t size = 0;
  std::shared_ptr<const void> keep;
  bool mapped = false;
};

class Fd {
public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  void reset(int fd) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
  }
  /// Closes now; false (errno set) when close reports an error (a deferred write error).
  bool close() {
    const int fd = fd_;
    fd_ = -1;
    return ::close(fd) == 0;
  }

private:
  int fd_;
};

/// Opens `file` for reading; throws InputError naming why it cannot be read. Returns its size.
std::size_t open_file(const fs::path& file, Fd& fd) {
  std::error_code ec;
  const fs::file_status status = fs::status(file, ec);
  if (!fs::exists(status)) fail(file, "no such file");
  if (fs::is_directory(status)) fail(file, "is a directory, not a .qbvh file");
  if (!fs::is_regular_file(status)) fail(file, "not a regular file");
  fd.reset(::open(file.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) {
    const int err = errno;
    fail(file, err == EACCES ? std::string("cannot be read (permission denied)")
                             : "cannot be opened (" + std::string(std::strerror(err)) + ")");
  }
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) fail(file, "cannot be read (" + std::string(std::strerror(errno)) + ")");
  if (!S_ISREG(st.st_mode)) fail(file, "not a regular file");
  return std::size_t(st.st_size);
}

/// Reads up to `size` bytes at `offset`; returns how many there were.
std::size_t read_at(const fs::path& file, int fd, unsigned char* out, std::size_t size, std::size_t offset) {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd, out + done, size - done, off_t(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(file, "cannot be read (" + std::string(std::strerror(errno)) + ")");
    if (n == 0) break;  // shrank while being read: the size checks refuse it
    done += std::size_t(n);
  }
  return done;
}

/// The whole file: mapped, or read into an aligned buffer where the file system cannot map it.
FileBytes map_file(const fs::path& file, int fd, std::size_t size) {
  FileBytes out;
  out.size = size;
  if (size == 0) return out;
  // MAP_POPULATE: the checksum reads every page at once anyway; faulting them in one call is faster.
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
  if (map != MAP_FAILED) {
    out.keep = std::shared_ptr<const void>(map, [size](const void* p) { ::munmap(const_cast<void*>(p), size); });
    out.data = static_cast<const unsigned char*>(map);
    out.mapped = true;
    return out;
  }
  auto* buffer = static_cast<unsigned char*>(::operator new(size, std::align_val_t(kSectionAlign)));
  out.keep = std::shared_ptr<const void>(buffer, [](const void* p) {
    ::operator delete(const_cast<void*>(p), std::align_val_t(kSectionAlign));
  });
  out.size = read_at(file, fd, buffer, size, 0);
  out.data = buffer;
  return out;
}

/// The checks of the fixed header, read on its own before the file is mapped (a large file that
/// is not a .qbvh is refused without reading it): signature, ABI, version, header checksum,
/// layout, and the file's size against it. `head` holds the file's first `n` bytes.
Header check_header(const fs::path& file, const unsigned char* head, std::size_t n, std::size_t file_size) {
  if (file_size == 0) fail(file, "empty file, not a quadvis BVH file (.qbvh)");
  if (std::memcmp(head, kSignature, std::min(n, sizeof kSignature)) != 0)
    fail(file, "not a quadvis BVH file (it does not start with the .qbvh signature)");
  if (n < kHeaderBytes)
    fail(file, "truncated (expected at least " + std::to_string(kHeaderBytes) + " bytes of header, file has " +
                   std::to_string(file_size) + ")");
  Header h;
  std::memcpy(&h, head, sizeof h);
  if (h.byte_order != kByteOrderMark) {
    if (h.byte_order == __builtin_bswap32(kByteOrderMark))
      fail(file, std::string("built on a different ABI (the other byte order)") + kRebuild);
    char mark[16];
    std::snprintf(mark, sizeof mark, "0x%08x", unsigned(h.byte_order));
    fail(file, std::string("built on a different ABI (byte-order mark ") + mark + ", expected 0x01020304)" + kRebuild);
  }
  if (h.version != kQbvhFormatVersion)
    fail(file, "unsupported .qbvh format version " + std::to_string(h.version) + " (this quadvis reads version " +
                   std::to_string(kQbvhFormatVersion) + ")" + kRebuild);
  const auto abi = [&](const char* what, std::uint64_t there, std::uint64_t here) {
    if (there != here)
      fail(file, std::string("built on a different ABI (") + what + " " + std::to_string(there) + " there, " +
                     std::to_string(here) + " here)" + kRebuild);
  };
  abi("node size", h.node_bytes, sizeof(WideNode4));
  abi("triangle block size", h.block_bytes, sizeof(Tri4));
  abi("section alignment", h.section_align, kSectionAlign);
  if (bvh::XxHash64::of(head, kHeaderChecksumCovers) != h.header_checksum)
    fail(file, "checksum mismatch in the header (the file is corrupted)");

  // The header is as written; now that its numbers describe this file.
  const auto inconsistent = [&](const std::string& what) {
    fail(file, "inconsistent header (" + what + "): not a file quadvis wrote" + kRebuild);
  };
  if (h.header_bytes != kHeaderBytes) inconsistent("header size " + std::to_string(h.header_bytes));
  if (h.reserved0 != 0 || h.reserved1 != 0) inconsistent("reserved fields not zero");
  if (h.max_leaf_size < 1 || h.max_leaf_size > 16) inconsistent("max_leaf_size " + std::to_string(h.max_leaf_size));
  if (h.bins < 2 || h.bins > 64) inconsistent("bins " + std::to_string(h.bins));
  // Counts bounded first, so that no product or sum below can overflow.
  constexpr std::uint64_t kMaxCount = std::uint64_t(1) << 40;
  if (h.node_count > kMaxCount || h.block_count > kMaxCount || h.tree_triangles > kMaxCount ||
      h.mesh_triangles > kMaxCount || h.mesh_vertices > kMaxCount)
    inconsistent("a count beyond 2^40");
  if (h.nodes_offset != kHeaderBytes) inconsistent("nodes at offset " + std::to_string(h.nodes_offset));
  const std::uint64_t nodes_end = h.nodes_offset + h.node_count * sizeof(WideNode4);
  if (h.blocks_offset != align_up(nodes_end)) inconsistent("blocks at offset " + std::to_string(h.blocks_offset));
  const std::uint64_t expected = h.blocks_offset + h.block_count * sizeof(Tri4);
  if (h.file_bytes != expected)
    inconsistent("file size " + std::to_string(h.file_bytes) + " where its sections end at " + std::to_string(expected));
  if (file_size < h.file_bytes)
    fail(file, "truncated (expected " + std::to_string(h.file_bytes) + " bytes, file has " + std::to_string(file_size) +
                   ")");
  if (file_size > h.file_bytes)
    fail(file, std::to_string(file_size - h.file_bytes) + " bytes after the end of the BVH (expected " +
                   std::to_string(h.file_bytes) + " bytes, file has " + std::to_string(file_size) + "): corrupted");
  return h;
}

/// The payload's checksum, and the padding between the sections.
void check_payload(const fs::path& file, const FileBytes& f, const Header& h) {
  if (f.size != h.file_bytes)  // changed since its size was taken
    fail(file, "truncated (expected " + std::to_string(h.file_bytes) + " bytes, file has " + std::to_string(f.size) + ")");
  if (bvh::XxHash64::of(f.data + kHeaderBytes, std::size_t(h.file_bytes - kHeaderBytes)) != h.payload_checksum)
    fail(file, "checksum mismatch in the nodes and triangle blocks (the file is corrupted)");
  for (std::uint64_t i = h.nodes_offset + h.node_count * sizeof(WideNode4); i < h.blocks_offset; ++i)
    if (f.data[i] != 0)
      fail(file, std::string("inconsistent header (padding before the blocks not zero): not a file quadvis wrote") +
                     kRebuild);
}

/// The tree's structure, checked without the mesh (see bvh_file.hpp); returns the number of
/// triangles the blocks hold (padding lanes not counted).
std::uint64_t check_structure(const fs::path& file, const Header& h, std::span<const WideNode4> nodes,
                              std::span<const Tri4> blocks) {
  const auto bad = [&](const std::string& what) {
    fail(file, "inconsistent structure (" + what + "): not a tree quadvis built" + kRebuild);
  };
  const auto at = [](std::size_t node, int slot) {
    return "node " + std::to_string(node) + " slot " + std::to_string(slot);
  };
  if (nodes.empty()) {
    if (!blocks.empty() || h.tree_triangles != 0) bad("triangle blocks without nodes");
    return 0;
  }
  if (blocks.empty()) bad("nodes without triangle blocks");
  const std::size_t max_blocks_per_leaf = (h.max_leaf_size + 3) / 4;

  std::uint64_t stored = 0;  // triangles, padding lanes not counted
  const auto check_block = [&](std::size_t b) {
    const Tri4& t = blocks[b];
    bool padding = false;
    for (int lane = 0; lane < 4; ++lane) {
      if (t.id[lane] >= h.mesh_triangles)
        bad("block " + std::to_string(b) + " lane " + std::to_string(lane) + ": triangle " + std::to_string(t.id[lane]) +
            " of a mesh of " + std::to_string(h.mesh_triangles));
      // Unused lanes repeat lane 0 (wide_node.hpp), and only at the end.
      const bool pad = lane > 0 && t.id[lane] == t.id[0];
      if (padding && !pad) bad("block " + std::to_string(b) + ": a triangle after a padding lane");
      padding = padding || pad;
      if (!pad) ++stored;
    }
  };

  struct Item {
    std::uint32_t node, depth;
    float lo[3], hi[3];  // the parent's box of this node (the root: none)
  };
  std::vector<std::uint8_t> node_seen(nodes.size(), 0), block_seen(blocks.size(), 0);
  std::vector<Item> stack;
  {
    Item root{0, 0, {}, {}};
    for (int k = 0; k < 3; ++k) root.lo[k] = -INFINITY, root.hi[k] = INFINITY;
    stack.push_back(root);
  }
  node_seen[0] = 1;
  std::size_t visited = 0;
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    ++visited;
    const WideNode4& n = nodes[it.node];
    for (const std::uint8_t p : n.pad)
      if (p != 0) bad("node " + std::to_string(it.node) + ": padding not zero");
    int used = 0;
    for (int i = 0; i < 4; ++i) {
      const float lo[3] = {n.lo_x[i], n.lo_y[i], n.lo_z[i]}, hi[3] = {n.hi_x[i], n.hi_y[i], n.hi_z[i]};
      const std::uint32_t child = n.child[i];
      if (child == bvh::kEmptySlot) {
        if (n.blocks[i] != 0) bad(at(it.node, i) + ": an empty slot with blocks");
        for (int k = 0; k < 3; ++k)
          if (!(lo[k] == INFINITY && hi[k] == -INFINITY)) bad(at(it.node, i) + ": an empty slot with a box");
        continue;
      }
      ++used;
      for (int k = 0; k < 3; ++k) {
        if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]) || !(lo[k] <= hi[k]))
          bad(at(it.node, i) + ": a box that is not finite and ordered");
        if (!(lo[k] >= it.lo[k] && hi[k] <= it.hi[k])) bad(at(it.node, i) + ": a box outside its parent's");
      }
      if (child & bvh::kLeafBit) {
        const std::uint32_t first = child & ~bvh::kLeafBit;
        const std::size_t count = n.blocks[i];
        if (count < 1 || count > max_blocks_per_leaf)
          bad(at(it.node, i) + ": a leaf of " + std::to_string(count) + " blocks");
        if (first >= blocks.size() || count > blocks.size() - first)
          bad(at(it.node, i) + ": leaf blocks " + std::to_string(first) + ".." + std::to_string(first + count - 1) +
              " of " + std::to_string(blocks.size()));
        for (std::size_t b = first; b < first + count; ++b) {
          if (block_seen[b]) bad("block " + std::to_string(b) + " in two leaves");
          block_seen[b] = 1;
          check_block(b);
          const Tri4& t = blocks[b];
          for (int lane = 0; lane < 4; ++lane)
            for (int k = 0; k < 3; ++k)
              for (const float c : {t.a[k][lane], t.b[k][lane], t.c[k][lane]})
                if (!(c >= lo[k] && c <= hi[k]))
                  bad("block " + std::to_string(b) + " lane " + std::to_string(lane) + ": a vertex outside its leaf's box");
        }
      } else {
        if (n.blocks[i] != 0) bad(at(it.node, i) + ": an inner child with blocks");
        if (child >= nodes.size())
          bad(at(it.node, i) + ": child " + std::to_string(child) + " out of range (" + std::to_string(nodes.size()) +
              " nodes)");
        if (child <= it.node) bad(at(it.node, i) + ": child " + std::to_string(child) + " is not after its parent");
        if (node_seen[child]) bad("node " + std::to_string(child) + " has two parents");
        // The traversal stack (wide_node.hpp) holds 3 entries per level: the builder never goes deeper.
        if (it.depth + 1 > std::uint32_t(bvh::kMaxBinaryDepth))
          bad("deeper than " + std::to_string(bvh::kMaxBinaryDepth) + " levels");
        node_seen[child] = 1;
        Item next{child, it.depth + 1, {lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
        stack.push_back(next);
      }
    }
    if (used == 0) bad("node " + std::to_string(it.node) + " has no children");
  }
  if (visited != nodes.size()) bad(std::to_string(nodes.size() - visited) + " nodes not in the tree");
  for (std::size_t b = 0; b < blocks.size(); ++b)
    if (!block_seen[b]) bad("block " + std::to_string(b) + " in no leaf");
  if (stored != h.tree_triangles)
    bad("the blocks hold " + std::to_string(stored) + " triangles, the header says " + std::to_string(h.tree_triangles));
  return stored;
}

/// The blocks against the mesh: each lane's vertices are bit for bit those of the mesh triangle
/// it names, and each non-zero-area triangle is stored exactly once (zero-area ones never).
void check_against_mesh(const fs::path& file, std::span<const Tri4> blocks, const Mesh& mesh) {
  const auto bad = [&](const std::string& what) {
    fail(file, "inconsistent structure (" + what + "): not a tree quadvis built for this mesh" + kRebuild);
  };
  const auto bits = [](float f) { return std::bit_cast<std::uint32_t>(f); };
  std::vector<std::uint8_t> count(mesh.triangles.size(), 0);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const Tri4& t = blocks[b];
    for (int lane = 0; lane < 4; ++lane) {
      const std::uint32_t id = t.id[lane];  // < triangle count: check_structure
      const Triangle& tri = mesh.triangles[id];
      for (int k = 0; k < 3; ++k)
        if (bits(t.a[k][lane]) != bits(mesh.positions[tri[0]][k]) || bits(t.b[k][lane]) != bits(mesh.positions[tri[1]][k]) ||
            bits(t.c[k][lane]) != bits(mesh.positions[tri[2]][k]))
          bad("block " + std::to_string(b) + " lane " + std::to_string(lane) + ": not the vertices of triangle " +
              std::to_string(id));
      if (lane > 0 && id == t.id[0]) continue;  // padding
      if (count[id]++) bad("triangle " + std::to_string(id) + " stored twice");
    }
  }
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const bool degenerate = is_degenerate(mesh, t);
    if (degenerate && count[t]) bad("zero-area triangle " + std::to_string(t) + " stored");
    if (!degenerate && !count[t]) bad("triangle " + std::to_string(t) + " missing");
  }
}

/// A verified file: header, sections, and what keeps them alive.
struct Verified {
  Header header;
  FileBytes bytes;
  std::span<const WideNode4> nodes;
  std::span<const Tri4> blocks;
};

/// Reads and checks `file`: everything, or everything but the mesh checks when `mesh` is null.
Verified read_verified(const fs::path& file, const Mesh* mesh) {
  Verified v;
  Fd fd(-1);
  const std::size_t size = open_file(file, fd);
  unsigned char head[kHeaderBytes];
  const std::size_t n = read_at(file, fd.get(), head, std::min(size, kHeaderBytes), 0);
  v.header = check_header(file, head, n, size);
  v.bytes = map_file(file, fd.get(), size);
  check_payload(file, v.bytes, v.header);
  const Header& h = v.header;
  if (mesh) {
    const auto stale = [&](const std::string& what) {
      fail(file, "stale: built for another mesh (" + what + ")" + kRebuild);
    };
    if (h.mesh_triangles != mesh->triangles.size())
      stale("triangle count differs: the file's mesh had " + std::to_string(h.mesh_triangles) + ", this one has " +
            std::to_string(mesh->triangles.size()));
    if (h.mesh_vertices != mesh->positions.size())
      stale("vertex count differs: the file's mesh had " + std::to_string(h.mesh_vertices) + ", this one has " +
            std::to_string(mesh->positions.size()));
    if (h.mesh_fingerprint != mesh_fingerprint(*mesh))
      stale("same counts, but vertex positions or triangle indices differ: the fingerprints do not match");
  }
  // Sections at 64-byte offsets of a page-aligned mapping (or a 64-byte-aligned buffer).
  if (h.node_count)
    v.nodes = {reinterpret_cast<const WideNode4*>(v.bytes.data + h.nodes_offset), std::size_t(h.node_count)};
  if (h.block_count)
    v.blocks = {reinterpret_cast<const Tri4*>(v.bytes.data + h.blocks_offset), std::size_t(h.block_count)};
  check_structure(file, h, v.nodes, v.blocks);
  if (mesh) check_against_mesh(file, v.blocks, *mesh);
  return v;
}

double ms_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

// ================================================================================= public

std::uint64_t bvh::mesh_fingerprint(std::span<const Vec3f> positions, std::span<const Triangle> triangles) {
  XxHash64 h(0);
  h.update(positions.data(), positions.size_bytes());
  h.update(triangles.data(), triangles.size_bytes());
  return h.digest();
}

std::uint64_t mesh_fingerprint(const Mesh& mesh) { return bvh::mesh_fingerprint(mesh.positions, mesh.triangles); }

QbvhFileInfo read_qbvh_info(const fs::path& path) {
  const auto start = std::chrono::steady_clock::now();
  const Verified v = read_verified(path, nullptr);
  const Header& h = v.header;
  QbvhFileInfo info;
  info.version = h.version;
  info.options.max_leaf_size = h.max_leaf_size;
  info.options.bins = h.bins;
  info.mesh_triangles = h.mesh_triangles;
  info.mesh_vertices = h.mesh_vertices;
  info.mesh_fingerprint = h.mesh_fingerprint;
  info.nodes = h.node_count;
  info.blocks = h.block_count;
  info.file_bytes = h.file_bytes;
  info.mapped = v.bytes.mapped;
  info.stats = bvh::wide_stats(v.nodes, v.blocks.size(), std::size_t(h.tree_triangles));
  info.stats.load_ms = ms_since(start);
  return info;
}

std::unique_ptr<Qbvh> load_qbvh(const Mesh& mesh, const fs::path& path, Isa isa) {
  const auto start = std::chrono::steady_clock::now();
  const Verified v = read_verified(path, &mesh);
  const Header& h = v.header;
  auto impl = std::make_unique<Qbvh::Impl>();
  impl->storage = v.bytes.keep;
  impl->node_count = v.nodes.size();
  impl->block_count = v.blocks.size();
  impl->view.nodes = v.nodes.empty() ? nullptr : v.nodes.data();
  impl->view.blocks = v.blocks.empty() ? nullptr : v.blocks.data();
  impl->view.mesh_positions = mesh.positions.data();
  impl->view.mesh_vertices = mesh.positions.size();
  impl->mesh_triangles = mesh.triangles.data();
  impl->mesh_triangle_count = mesh.triangles.size();
  impl->options.max_leaf_size = h.max_leaf_size;
  impl->options.bins = h.bins;
  impl->stats = bvh::wide_stats(v.nodes, v.blocks.size(), std::size_t(h.tree_triangles));
  bvh::set_isa(*impl, isa);
  impl->stats.wide8_node_bytes = impl->nodes8.size() * sizeof(bvh::WideNode8);
  impl->stats.load_ms = ms_since(start);
  return QbvhAccess::make(std::move(impl));
}

// ================================================================================= writing

namespace bvh {

void write_qbvh_file(const Qbvh& bvh, const fs::path& file, const std::string& name) {
  const Qbvh::Impl& q = QbvhAccess::impl(bvh);
  const std::span<const Vec3f> positions(q.view.mesh_positions, q.view.mesh_vertices);
  const std::span<const Triangle> triangles(q.mesh_triangles, q.mesh_triangle_count);
  const FourWideNodes four = four_wide(q);
  const std::span<const WideNode4> nodes = four.nodes;
  const std::span<const Tri4> blocks = q.blocks();

  Header h{};
  std::memcpy(h.signature, kSignature, sizeof kSignature);
  h.byte_order = kByteOrderMark;
  h.version = kQbvhFormatVersion;
  h.header_bytes = kHeaderBytes;
  h.node_bytes = sizeof(WideNode4);
  h.block_bytes = sizeof(Tri4);
  h.section_align = kSectionAlign;
  h.max_leaf_size = q.options.max_leaf_size;
  h.bins = q.options.bins;
  h.mesh_triangles = triangles.size();
  h.mesh_vertices = positions.size();
  h.mesh_fingerprint = bvh::mesh_fingerprint(positions, triangles);
  h.tree_triangles = q.stats.triangles;
  h.nodes_offset = kHeaderBytes;
  h.node_count = nodes.size();
  const std::uint64_t nodes_end = h.nodes_offset + nodes.size_bytes();
  h.blocks_offset = align_up(nodes_end);
  h.block_count = blocks.size();
  h.file_bytes = h.blocks_offset + blocks.size_bytes();
  const std::vector<unsigned char> padding(std::size_t(h.blocks_offset - nodes_end), 0);
  XxHash64 payload(0);
  payload.update(nodes.data(), nodes.size_bytes());
  payload.update(padding.data(), padding.size());
  payload.update(blocks.data(), blocks.size_bytes());
  h.payload_checksum = payload.digest();
  h.header_checksum = XxHash64::of(&h, kHeaderChecksumCovers);

  Fd fd(::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666));
  const auto failed = [&](const char* what) {
    throw RunError(name + ": cannot " + what + " (" + std::strerror(errno) + ")");
  };
  if (fd.get() < 0) failed("create the file");
  const auto put = [&](const void* data, std::size_t bytes) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    while (bytes > 0) {
      const ssize_t n = ::write(fd.get(), p, std::min<std::size_t>(bytes, std::size_t(1) << 30));
      if (n < 0 && errno == EINTR) continue;
      if (n == 0) errno = EIO;
      if (n <= 0) failed("write the file");
      p += n;
      bytes -= std::size_t(n);
    }
  };
  put(&h, sizeof h);
  put(nodes.data(), nodes.size_bytes());
  put(padding.data(), padding.size());
  put(blocks.data(), blocks.size_bytes());
  if (!fd.close()) failed("write the file");
}

}  // namespace bvh

}  // namespace quadvis
