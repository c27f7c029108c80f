#!/bin/sh
# Installs the Debian 12 packages quadvis builds and tests with (idempotent).
#
# ParaView (for the test that opens our outputs in it, tests/paraview): the `paraview` package
# (pvbatch, pvpython) installs side by side with libvtk9-dev, but its Python modules,
# python3-paraview, conflict with python3-vtk9, which libvtk9-dev needs. So python3-paraview is
# downloaded and unpacked (not installed) into QUADVIS_PARAVIEW_PYTHON_DIR, where CMake looks
# for it (cache variable QUADVIS_PARAVIEW_PYTHON_DIR, same default).
set -eu
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
PARAVIEW_PYTHON_DIR=${QUADVIS_PARAVIEW_PYTHON_DIR:-/opt/quadvis/python3-paraview}

$SUDO apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  build-essential cmake g++ pkg-config \
  libopenmesh-dev libcgal-dev libcgal-demo libvtk9-dev libtbb-dev \
  libcli11-dev libfmt-dev nlohmann-json3-dev zlib1g-dev libpng-dev libgtest-dev \
  libembree-dev libopenmpi-dev openmpi-bin >/dev/null
# --no-install-recommends: paraview recommends python3-paraview, which would remove libvtk9-dev.
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  paraview xvfb xauth >/dev/null

if [ ! -d "$PARAVIEW_PYTHON_DIR/usr/lib/python3/dist-packages/paraview" ]; then
  version=$(dpkg-query -W -f='${Version}' paraview)
  tmp=$(mktemp -d)
  chmod 777 "$tmp"  # apt-get download writes as the _apt user when it can
  (cd "$tmp" && apt-get download -qq "python3-paraview=$version")
  $SUDO mkdir -p "$PARAVIEW_PYTHON_DIR"
  $SUDO dpkg -x "$tmp"/python3-paraview_*.deb "$PARAVIEW_PYTHON_DIR"
  rm -rf "$tmp"
fi
