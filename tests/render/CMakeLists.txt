# The renderer of `quadvis render` (lib/src/query/render.cpp) and its PNG files (lib/src/io/png_writer.cpp).
quadvis_add_test(render_test render_test.cpp png_test.cpp)
