#!/usr/bin/env bash
# Installs what vsi needs on Debian 12 (as root, or with sudo), only what is missing.
set -euo pipefail
pkgs=(cmake g++ gcc make libopenvdb-dev libtbb-dev libopenexr-dev libimath-dev libboost-dev libboost-iostreams-dev
      libpng-dev libjpeg62-turbo-dev libgtest-dev libopenvdb-tools python3
      # the style check (ctest format, make format)
      clang-format
      # bench/accuracy: the oracle Hermite RBF (vsi_rbf), header-only Eigen
      libeigen3-dev
      # the Blender add-on's test (tests/blender: about a minute, skipped without it)
      blender
      # `make sanitize` and `make fuzz` (clang, its sanitizer runtimes and libFuzzer,
      # llvm-symbolizer for the reports)
      clang libclang-rt-14-dev llvm)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  # No recommended packages: they add ~460 MB (llvm-14-dev, GPU drivers,
  # speech models) that nothing here uses, and their install time.
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
