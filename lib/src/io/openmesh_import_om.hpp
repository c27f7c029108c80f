#pragma once
// Private to openmesh_import.cpp: the OM pre-check (see openmesh_import_scan.hpp for why).
//
// OpenMesh 9.0's OM reader, as it behaves: the library is built with assertions on, and the
// reader asserts on the chunk headers it reads (a position chunk must be 3-D, a colour 3-D, a
// status 1-D, ...), so one flipped bit in a chunk header aborts the whole process. It loops over
// the header's element counts without looking for the end of the file, restores custom
// properties into the kernel by the header's counts (an assertion again when the kernel has a
// different number of elements), and reports success for a file cut short between chunks.
// This walk follows the reader chunk by chunk, with OpenMesh's own chunk-header decoding, and
// refuses every chunk the reader would assert on, run past the end with, or misread.

#include "io/openmesh_import_scan.hpp"

#include <OpenMesh/Core/IO/OMFormat.hh>
#include <OpenMesh/Core/IO/writer/OMWriter.hh>

#include <string>

namespace quadvis::io::detail {

struct OmCounts {
  std::uint64_t vertices = 0, faces = 0, edges = 0;
};

/// Walks every chunk of an OM file (after its 16-byte header) as OpenMesh's reader will.
inline void walk_om(const std::filesystem::path& file, const MappedFile& bytes, const OmCounts& n) {
  namespace F = OpenMesh::IO::OMFormat;
  using Chunk = F::Chunk;
  const char* p = bytes.data() + 16;
  const char* const end = bytes.data() + bytes.size();
  const char kind = bytes.data()[2];
  const auto version = static_cast<std::uint8_t>(bytes.data()[3]);
  if (version > OpenMesh::IO::_OMWriter_::get_version())
    fail(file, "OM version " + std::to_string(F::major_version(version)) + "." + std::to_string(F::minor_version(version)) +
                   " is newer than OpenMesh's reader supports");
  const bool typed_custom = version > F::mk_version(2, 1);  // custom chunks name their value type
  // The reader fills the kernel's elements by these chunks; custom properties restored before
  // (or twice) would not match the kernel's element count.
  bool have_positions = n.vertices == 0, have_faces = n.faces == 0, have_halfedges = n.edges == 0;

  for (std::size_t index = 0;; ++index) {
    if (end - p < 2) return;  // the reader stops at the end of the file, with or without a sentinel
    const std::string chunk = "OM chunk " + std::to_string(index);
    Chunk::Header h{};
    h << load<std::uint16_t>(p, false);
    p += 2;
    auto need = [&](std::uint64_t count) {
      if (static_cast<std::uint64_t>(end - p) < count) fail(file, "truncated: " + chunk + " ends past the end of the file");
      p += count;
    };
    auto need_dims = [&](std::size_t dims, const char* what) {
      if (F::dimensions(h) != dims) fail(file, "malformed: " + chunk + " holds " + what + " of " +
                                                   std::to_string(F::dimensions(h)) + " dimensions");
    };
    auto integer_bytes = [&] { return std::uint64_t{1} << h.bits_; };  // Integer_8 .. Integer_64
    auto float_vectors = [&](std::uint64_t count, const char* what) {  // 3-D float or double
      need_dims(3, what);
      if (h.bits_ > 1) fail(file, "malformed: " + chunk + " holds " + what + " of an unknown size");
      need(count * (h.bits_ == 0 ? 12 : 24));
    };
    auto custom = [&](const char* what, bool have_elements) {
      if (!have_elements) fail(file, std::string("unsupported: ") + chunk + " holds " + what +
                                         " properties before the file's " + what + " topology");
      if (typed_custom) {
        need(1);
        need(static_cast<std::uint8_t>(p[-1]));  // the value type's name
      }
      need(4);
      need(load<std::uint32_t>(p - 4, false));
    };
    auto skip_unknown = [&](std::uint64_t count) { need(count * F::vector_size(h)); };
    if (h.name_) {
      need(1);
      need(static_cast<std::uint8_t>(p[-1]));
    }
    switch (h.entity_) {
      case Chunk::Entity_Vertex:
        switch (h.type_) {
          case Chunk::Type_Pos:
            if (have_positions && n.vertices > 0) fail(file, "malformed: a second OM position chunk");
            float_vectors(n.vertices, "positions");
            have_positions = true;
            break;
          case Chunk::Type_Normal: float_vectors(n.vertices, "normals"); break;
          case Chunk::Type_Texcoord: need_dims(2, "texture coordinates"); need(n.vertices * 8); break;
          case Chunk::Type_Color: need_dims(3, "colours"); need(n.vertices * 3); break;
          case Chunk::Type_Status: need_dims(1, "status"); need(n.vertices * 4); break;
          case Chunk::Type_Custom: custom("vertex", have_positions); break;
          case Chunk::Type_Topology: need(n.vertices * integer_bytes()); break;
          default: skip_unknown(n.vertices);
        }
        break;
      case Chunk::Entity_Face:
        switch (h.type_) {
          case Chunk::Type_Topology:
            if (have_faces && n.faces > 0) fail(file, "malformed: a second OM face topology chunk");
            if (version < F::mk_version(2, 0)) {
              for (std::uint64_t f = 0; f < n.faces; ++f) {
                std::uint64_t corners = kind == 'T' ? 3 : 4;
                if (kind == 'P') {
                  need(2);
                  corners = load<std::uint16_t>(p - 2, false);
                }
                need(corners * integer_bytes());
              }
            } else {
              need(n.faces * integer_bytes());
            }
            have_faces = true;
            break;
          case Chunk::Type_Normal: float_vectors(n.faces, "face normals"); break;
          case Chunk::Type_Color: need_dims(3, "face colours"); need(n.faces * 3); break;
          case Chunk::Type_Status: need_dims(1, "face status"); need(n.faces * 4); break;
          case Chunk::Type_Custom: custom("face", have_faces); break;
          default: skip_unknown(n.faces);
        }
        break;
      case Chunk::Entity_Edge:
        switch (h.type_) {
          case Chunk::Type_Custom: custom("edge", have_halfedges); break;
          case Chunk::Type_Status: need_dims(1, "edge status"); need(n.edges * 4); break;
          default: skip_unknown(n.edges);
        }
        break;
      case Chunk::Entity_Halfedge:
        switch (h.type_) {
          case Chunk::Type_Custom: custom("halfedge", have_halfedges); break;
          case Chunk::Type_Topology:
            if (have_halfedges && n.edges > 0) fail(file, "malformed: a second OM halfedge topology chunk");
            need(n.edges * 6 * integer_bytes());
            have_halfedges = true;
            break;
          case Chunk::Type_Status: need_dims(1, "halfedge status"); need(2 * n.edges * 4); break;
          // Per-halfedge texture coordinates: the reader asserts they are 2-D (a fuzzing find:
          // regressions/mesh_om/halfedge_texcoord_chunk_of_1_dimension.om aborted the process).
          case Chunk::Type_Texcoord: need_dims(2, "halfedge texture coordinates"); need(2 * n.edges * 8); break;
          default: skip_unknown(2 * n.edges);
        }
        break;
      case Chunk::Entity_Mesh:
        if (h.type_ == Chunk::Type_Custom)
          custom("mesh", true);
        else
          skip_unknown(1);
        break;
      case Chunk::Entity_Sentinel:
        return;
      default:
        fail(file, "malformed: " + chunk + " is of an unknown kind");
    }
  }
}

}  // namespace quadvis::io::detail
