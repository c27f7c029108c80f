#pragma once
/// \file PNG files of rendered images, through libpng (implemented in lib/src/io, the only place
/// libpng appears).

#include <quadvis/render.hpp>

#include <filesystem>

namespace quadvis::io {

/// Writes `image` as an 8-bit RGB PNG (no timestamp or other varying chunk: the same image
/// gives the same bytes), atomically (write_atomically): a failed write leaves no file.
/// Throws InputError for a missing output folder, RunError when writing fails.
void write_png(const std::filesystem::path& path, const render::Image& image);

/// Reads an 8-bit (or 16-bit, reduced to 8) PNG of any colour type as RGB8 (alpha dropped,
/// grey expanded, palettes resolved). Throws InputError for a missing, unreadable or non-PNG file.
render::Image read_png(const std::filesystem::path& path);

}  // namespace quadvis::io
