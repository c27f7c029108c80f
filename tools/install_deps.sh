#!/bin/sh
# Installs the Debian 12 packages quadvis builds and tests with (idempotent).
set -eu
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
$SUDO apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  build-essential cmake g++ pkg-config \
  libopenmesh-dev libcgal-dev libcgal-demo libvtk9-dev libtbb-dev \
  libcli11-dev libfmt-dev nlohmann-json3-dev zlib1g-dev libgtest-dev \
  libembree-dev >/dev/null
