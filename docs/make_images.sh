#!/bin/sh
# Renders the pictures of README.md into docs/images/ with quadvis itself: every picture is made
# by the commands below, nothing else. Run from the checkout after building (build/):
#
#   docs/make_images.sh [QUADVIS_BINARY]
#
# Meshes: data/city_block.off is shipped; armadillo.off comes from Debian's libcgal-demo,
# extracted into build/real-meshes at configure time; the living room is 'The Grey & White Room'
# by Wig42 (Benedikt Bitterli's Mitsuba version, converted to one PLY), not shipped here: set
# QUADVIS_SHARED_MESHES to the folder holding bitterli_living_room.ply (default ../shared/meshes;
# its README names the source repository and commit).
set -eu
cd "$(dirname "$0")/.."
Q=${1:-build/tools/quadvis}
REAL=${QUADVIS_REAL_MESHES:-build/real-meshes}
SHARED=${QUADVIS_SHARED_MESHES:-../shared/meshes}
OUT=docs/images
WORK=${QUADVIS_IMAGES_WORK:-build/docs-images}  # the results the pictures are made from (not committed)
mkdir -p "$OUT" "$WORK"

# 1. AO baked onto a scanned mesh (per vertex, 256 samples), shown grey.
"$Q" ao "$REAL/armadillo.off" -o "$WORK/armadillo_ao.vtp" --samples 256 --quiet
"$Q" render "$WORK/armadillo_ao.vtp" -o "$OUT/armadillo_ao.png" --width 800 --height 600 --up y --azimuth 215

# 2. An interior scene shaded by the renderer's own per-pixel AO (256 rays a pixel reaching 0.6 m)
#    from a camera inside the room (640 x 480 keeps the PNG under 300 KB).
"$Q" render "$SHARED/bitterli_living_room.ply" -o "$OUT/living_room.png" --width 640 --height 480 \
  --camera 4.6,1.6,-3.3:1.2,0.8,-0.4:0,1,0 --fov 60 --ao-samples 256 --ao-distance 0.6

# 3. Line of sight from an observer 7 above the tallest tower's roof to points along every street
#    (0.2 above the ground): green visible, red blocked up to the first hit (dot), faint beyond.
awk 'BEGIN {
  print "x0,y0,z0,x1,y1,z1"
  for (i = 0; i <= 4; i++) for (k = 0; k < 8; k++) {
    s = 0.6 + 1.25 * k
    printf "8.75,6.25,12,%g,%g,0.2\n", 2.5 * i, s
    printf "8.75,6.25,12,%g,%g,0.2\n", s, 2.5 * i
  }
}' > "$WORK/pairs.csv"
"$Q" los data/city_block.off --pairs "$WORK/pairs.csv" -o "$WORK/los.vtp" --quiet
"$Q" render "$WORK/los.vtp" -o "$OUT/city_los.png" --mesh data/city_block.off --width 800 --height 600

# 4. Coverage of four cameras on masts at the block's corners: per-vertex ViewCount (viridis),
#    the cameras as dots.
printf 'x,y,z\n-1,-1,3\n11,-1,3\n11,11,3\n-1,11,3\n' > "$WORK/views.csv"
"$Q" visibility data/city_block.off --viewpoints "$WORK/views.csv" -o "$WORK/coverage.vtp" --quiet
"$Q" render "$WORK/coverage.vtp" -o "$OUT/city_coverage.png" --overlay "$WORK/coverage_viewpoints.vtp" \
  --width 800 --height 600

ls -l "$OUT"
