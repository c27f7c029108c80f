// PNG files through libpng. libpng reports errors by longjmp; the functions that call it keep
// only plain data between setjmp and the calls (no object with a destructor is skipped), and
// turn a failure into a message that the C++ side throws.
#include <quadvis/error.hpp>
#include <quadvis/io.hpp>
#include <quadvis/png.hpp>

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadvis::io {

namespace {

namespace fs = std::filesystem;

struct PngError {
  char message[256] = "";
};

void on_error(png_structp png, png_const_charp message) {
  auto* err = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(err->message, sizeof err->message, "%s", message ? message : "libpng error");
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}  // warnings (e.g. about sRGB profiles) are not ours to print

/// Writes rows of width×3 bytes to `file`; false (and err filled) on failure.
bool write_rows(std::FILE* file, const render::Image& image, PngError& err) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
  if (!png) {
    std::snprintf(err.message, sizeof err.message, "cannot create the PNG writer");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    if (!info) std::snprintf(err.message, sizeof err.message, "cannot create the PNG writer");
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, png_uint_32(image.width), png_uint_32(image.height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 9);
  png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
  png_write_info(png, info);
  const std::size_t stride = std::size_t(image.width) * 3;
  for (int y = 0; y < image.height; ++y)
    png_write_row(png, const_cast<png_bytep>(image.rgb.data() + std::size_t(y) * stride));
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

struct ReadInfo {
  png_uint_32 width = 0, height = 0;
};

/// Reads the whole image from `file` into `out` (resized here); false (and err filled) on failure.
bool read_rows(std::FILE* file, std::vector<std::uint8_t>& out, ReadInfo& size, PngError& err) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
  if (!png) {
    std::snprintf(err.message, sizeof err.message, "cannot create the PNG reader");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    if (!info) std::snprintf(err.message, sizeof err.message, "cannot create the PNG reader");
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_init_io(png, file);
  png_set_user_limits(png, 1u << 15, 1u << 15);
  png_read_info(png, info);
  png_set_expand(png);  // palette → RGB, low-bit grey → 8 bits, tRNS → alpha
  png_set_strip_16(png);
  png_set_strip_alpha(png);
  png_set_gray_to_rgb(png);
  png_read_update_info(png, info);
  size.width = png_get_image_width(png, info);
  size.height = png_get_image_height(png, info);
  if (png_get_rowbytes(png, info) != std::size_t(size.width) * 3) {
    std::snprintf(err.message, sizeof err.message, "unexpected PNG layout");
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  out.resize(std::size_t(size.width) * std::size_t(size.height) * 3);
  for (png_uint_32 y = 0; y < size.height; ++y) png_read_row(png, out.data() + std::size_t(y) * size.width * 3, nullptr);
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

}  // namespace

void write_png(const fs::path& path, const render::Image& image) {
  if (image.width < 1 || image.height < 1 || image.rgb.size() != std::size_t(image.width) * std::size_t(image.height) * 3)
    throw std::invalid_argument("write_png: the image's size and pixels disagree");
  write_atomically(path, [&](const fs::path& tmp) {
    std::FILE* file = std::fopen(tmp.c_str(), "wb");
    if (!file) throw RunError(path.string() + ": cannot open for writing: " + std::strerror(errno));
    PngError err;
    const bool ok = write_rows(file, image, err);
    const bool flushed = std::fflush(file) == 0 && !std::ferror(file);
    const int saved_errno = errno;
    const bool closed = std::fclose(file) == 0;
    if (!ok) throw RunError(path.string() + ": cannot write PNG: " + err.message);
    if (!flushed || !closed) throw RunError(path.string() + ": cannot write PNG: " + std::strerror(saved_errno));
  });
}

render::Image read_png(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a file");
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) throw InputError(path.string() + ": cannot open for reading");
  unsigned char signature[8] = {};
  const bool is_png = std::fread(signature, 1, 8, file) == 8 && png_sig_cmp(signature, 0, 8) == 0;
  if (!is_png) {
    std::fclose(file);
    throw InputError(path.string() + ": not a PNG file");
  }
  std::rewind(file);
  render::Image image;
  ReadInfo size;
  PngError err;
  const bool ok = read_rows(file, image.rgb, size, err);
  std::fclose(file);
  if (!ok) throw InputError(path.string() + ": cannot read PNG: " + err.message);
  image.width = int(size.width);
  image.height = int(size.height);
  return image;
}

}  // namespace quadvis::io
