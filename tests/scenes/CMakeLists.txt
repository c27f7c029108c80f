# The analytic scenes (lib/src/geometry/scenes.cpp): counts, closedness, winding; and the copies
# shipped in data/, which must be what tools/generate_scenes.cpp writes today.
quadvis_add_test(scenes_test scenes_test.cpp data_files_test.cpp)
add_dependencies(scenes_test quadvis_generate_scenes)
target_compile_definitions(scenes_test PRIVATE
  QUADVIS_GENERATE_SCENES="$<TARGET_FILE:quadvis_generate_scenes>")
