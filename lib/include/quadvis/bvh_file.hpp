#pragma once
/// \file The saved quad-BVH: a `.qbvh` file holds a built Qbvh's nodes and triangle blocks, so a
/// query can load the tree instead of building it again (`quadvis build`, `--bvh FILE`).
///
/// A file is trusted for nothing. Loading checks, in this order, and refuses with an InputError
/// "<file>: <problem>": it is a readable regular file; it starts with the signature; it was
/// written on this ABI (byte order, node and block sizes); its format version is this one; the
/// header's checksum; the section layout against the file's size (truncated or trailing bytes) —
/// all from the 128-byte header read on its own, so a large file that is not a .qbvh is refused
/// without being read —; then, the file mapped, the payload's checksum; that it was built for *this* mesh (triangle count, vertex count and a
/// fingerprint of positions and triangle indices, each named when it differs: "stale"); and
/// last the structure itself, so that even a file with correct checksums but inconsistent
/// content (a crafted one) is refused instead of traversed: every child index in range and after
/// its parent, every node reached exactly once, depth within the traversal stack, every leaf's
/// blocks in range and in exactly one leaf, empty slots empty, every box finite and holding what
/// is below it, and every block lane the very triangle of the mesh it names (its id in range,
/// its vertex coordinates bit for bit the mesh's), each non-zero-area triangle of the mesh
/// exactly once. A file that passes answers every ray exactly as the tree it was saved from.
///
/// The file is memory-mapped read-only and traced in place (read into memory when the file system
/// cannot map it). It must not be changed while a tree loaded from it lives: `save_qbvh` (and
/// `quadvis build`) write a new file and rename it over the old one, which leaves a mapping of
/// the old file intact, but a program that truncates the file in place would crash the reader.
///
/// Format, version 1 (all integers little-endian; the layout is WideNode4 and Tri4 as in memory):
///
///   offset size  field
///        0    8  signature         "QVBVH\0\r\n"
///        8    4  byte-order mark   0x01020304 (on disk 04 03 02 01)
///       12    4  format version    1
///       16    4  header bytes      128
///       20    2  node bytes        sizeof(WideNode4) = 128
///       22    2  block bytes       sizeof(Tri4) = 160
///       24    2  section alignment 64 (WideNode4 is alignas(64))
///       26    2  reserved          0
///       28    4  max_leaf_size     builder options used
///       32    4  bins
///       36    4  reserved          0
///       40    8  mesh triangles    the mesh's triangle count (zero-area ones included)
///       48    8  mesh vertices     its vertex count
///       56    8  mesh fingerprint  XXH64 of the positions (float32 x y z per vertex), then of the
///                                  triangles (uint32 a b c each), as one stream, seed 0
///       64    8  tree triangles    triangles in the tree: the mesh's non-zero-area ones
///       72    8  nodes offset      128: the header's end, a multiple of 64
///       80    8  node count        nodes[0] is the root; 0 for an empty tree
///       88    8  blocks offset     the nodes' end rounded up to 64 (zero padding before it)
///       96    8  block count
///      104    8  file bytes        blocks offset + block count x 160
///      112    8  payload checksum  XXH64 (seed 0) of bytes [128, file bytes)
///      120    8  header checksum   XXH64 (seed 0) of bytes [0, 120)
///
/// XXH64 is Yann Collet's xxHash64 (checked against its reference values), implemented in
/// bvh_file.cpp: quadvis_core links no zlib, and a 64-bit hash at about 18 GB/s beats zlib's
/// 32-bit crc32 at about 5.5 GB/s on the development machine.

#include <quadvis/bvh.hpp>
#include <quadvis/mesh.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>

namespace quadvis {

/// The .qbvh format version this quadvis writes and reads.
inline constexpr std::uint32_t kQbvhFormatVersion = 1;

/// What a .qbvh file says about itself, once its header, checksums and structure are verified.
struct QbvhFileInfo {
  std::uint32_t version = 0;
  BuildOptions options;
  std::uint64_t mesh_triangles = 0, mesh_vertices = 0, mesh_fingerprint = 0;
  std::uint64_t nodes = 0, blocks = 0;
  std::uint64_t file_bytes = 0;
  BvhStats stats;       ///< the tree's shape (build_ms 0; load_ms the time to read and verify)
  bool mapped = false;  ///< read in place through mmap (false: read into memory)
};

/// The fingerprint a .qbvh stores of the mesh it was built for (see the format above).
std::uint64_t mesh_fingerprint(const Mesh& mesh);

/// Writes `bvh` (and the fingerprint of the mesh it was built for or loaded against, which must
/// still be alive and unchanged) to `path`, atomically through io::write_atomically: a failed save
/// leaves nothing behind and an existing file untouched. The same tree gives the same bytes.
/// Throws InputError when the folder is missing, RunError when writing fails.
/// (Defined in quadvis_io, beside the atomic writer; everything else here is quadvis_core.)
void save_qbvh(const Qbvh& bvh, const std::filesystem::path& path);

/// Loads the tree saved in `path` for `mesh` (which must outlive it), checked as described above,
/// tracing with `isa`. Throws InputError "<path>: <problem>" when the file is refused.
std::unique_ptr<Qbvh> load_qbvh(const Mesh& mesh, const std::filesystem::path& path, Isa isa = default_isa());

/// Everything load_qbvh checks that needs no mesh (all but staleness and the blocks' coordinates
/// against the mesh), and what the file says. Throws InputError as load_qbvh.
QbvhFileInfo read_qbvh_info(const std::filesystem::path& path);

}  // namespace quadvis
