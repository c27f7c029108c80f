// PNG files (png.hpp): what is written reads back pixel for pixel, the same image gives the same
// bytes, and failures leave nothing behind.
#include "support/run.hpp"

#include <quadvis/error.hpp>
#include <quadvis/png.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace quadvis {
namespace {

render::Image gradient(int w, int h) {
  render::Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.set(x, y, {std::uint8_t(x * 255 / w), std::uint8_t(y * 255 / h), std::uint8_t((x ^ y) & 255)});
  return img;
}

TEST(Png, RoundTripsEveryPixelAndTheSameImageGivesTheSameBytes) {
  test::TempDir dir;
  const render::Image img = gradient(37, 23);
  io::write_png(dir / "a.png", img);
  io::write_png(dir / "b.png", img);
  const render::Image back = io::read_png(dir / "a.png");
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.rgb, img.rgb);
  const std::string bytes = test::read_file(dir / "a.png");
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  EXPECT_EQ(bytes, test::read_file(dir / "b.png"));
  EXPECT_EQ(dir.files(), (std::vector<std::string>{"a.png", "b.png"}));  // no temporary left
}

TEST(Png, MissingFolderIsAnInputErrorAndWritesNothing) {
  test::TempDir dir;
  EXPECT_THROW(io::write_png(dir / "no" / "a.png", gradient(4, 4)), InputError);
  EXPECT_TRUE(dir.files().empty());
}

TEST(Png, ReadingRefusesMissingAndNonPngFiles) {
  test::TempDir dir;
  EXPECT_THROW(io::read_png(dir / "none.png"), InputError);
  dir.write("text.png", "not a png at all");
  try {
    io::read_png(dir / "text.png");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a PNG file"), std::string::npos) << e.what();
  }
  // A PNG cut short: the signature is right, the data is not.
  io::write_png(dir / "whole.png", gradient(40, 40));
  dir.write("cut.png", test::read_file(dir / "whole.png").substr(0, 60));
  EXPECT_THROW(io::read_png(dir / "cut.png"), InputError);
}

}  // namespace
}  // namespace quadvis
