#!/bin/sh
# Extracts real meshes from Debian's libcgal-demo data into DIR (default: ./real-meshes).
# The package ships them as /usr/share/doc/libcgal-dev/data.tar.gz (data/meshes/*.off).
# Exits 0 with a note when the package is absent, so a build without it still configures.
set -eu
dir=${1:-real-meshes}
tarball=/usr/share/doc/libcgal-dev/data.tar.gz
[ -f "$tarball" ] || tarball=/usr/share/doc/libcgal-demo/data.tar.gz
if [ ! -f "$tarball" ]; then
  echo "libcgal-demo data not found (apt-get install libcgal-demo); real-mesh tests will skip" >&2
  exit 0
fi
mkdir -p "$dir"
for m in armadillo bunny00 ChineseDragon-10kv refined_elephant elephant knot1 cow; do
  [ -f "$dir/$m.off" ] && continue
  tar -xzf "$tarball" -O "data/meshes/$m.off" > "$dir/$m.off.tmp" && mv "$dir/$m.off.tmp" "$dir/$m.off"
done
