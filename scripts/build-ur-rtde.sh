#!/usr/bin/env bash
# Builds the ur_rtde 1.6.5 C++ library for shelfbot's `ur-rtde` cargo feature, from a fresh
# Debian/Ubuntu machine.
#
# The PyPI wheel ships librtde.so without headers, so this takes the C++ source (a CMake
# project) from the PyPI sdist, installs what the build needs from Debian (cmake, make, g++,
# Boost system/thread/program_options, pip) when it is missing, and builds and installs the
# library alone (no Python bindings, no examples) into a prefix. Then, in a target dir of its
# own (the feature changes proc-macro2's features, which would rebuild every dependency of
# the default build):
#
#   CARGO_TARGET_DIR=target/feat-ur-rtde UR_RTDE_PREFIX=$PWD/target/ur-rtde \
#     cargo test --features ur-rtde --test drivers_ur_rtde
#
# build.rs links librtde with an rpath to <prefix>/lib, so no LD_LIBRARY_PATH is needed.
#
# Usage: scripts/build-ur-rtde.sh [PREFIX]
#   PREFIX      install prefix (default: $UR_RTDE_PREFIX, else target/ur-rtde)
#   JOBS=N      parallel compile jobs (default: 2)
#   PYTHON=...  the Python whose pip downloads the sdist (default: python3)
#   UR_RTDE_SDIST=path/to/ur_rtde-1.6.5.tar.gz  use this sdist instead of downloading it
# Does nothing when the prefix already holds the headers and librtde.so.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PREFIX=${1:-${UR_RTDE_PREFIX:-$ROOT/target/ur-rtde}}
case "$PREFIX" in /*) ;; *) PREFIX="$PWD/$PREFIX" ;; esac
JOBS=${JOBS:-2}
PY=${PYTHON:-python3}
VERSION=1.6.5

if [ -f "$PREFIX/include/ur_rtde/rtde_control_interface.h" ] && [ -e "$PREFIX/lib/librtde.so" ]; then
  echo "build-ur-rtde: already installed in $PREFIX"
  exit 0
fi

need=()
command -v cmake >/dev/null || need+=(cmake)
command -v make >/dev/null || need+=(make)
command -v c++ >/dev/null || need+=(g++)
[ -e /usr/include/boost/system/error_code.hpp ] || need+=(libboost-system-dev)
[ -e /usr/include/boost/thread.hpp ] || need+=(libboost-thread-dev)
[ -e /usr/include/boost/program_options.hpp ] || need+=(libboost-program-options-dev)
if [ -z "${UR_RTDE_SDIST:-}" ]; then
  command -v "$PY" >/dev/null || need+=(python3)
  "$PY" -m pip --version >/dev/null 2>&1 || need+=(python3-pip)
fi
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null || { echo "build-ur-rtde: need root or sudo to install: ${need[*]}" >&2; exit 1; }
    SUDO=sudo
  fi
  echo "build-ur-rtde: installing ${need[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

start=$SECONDS
WORK=$(mktemp -d "${TMPDIR:-/tmp}/ur-rtde-build.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
if [ -n "${UR_RTDE_SDIST:-}" ]; then
  cp "$UR_RTDE_SDIST" "$WORK/ur_rtde-$VERSION.tar.gz"
else
  # --no-binary: the sdist, not the wheel. pip prepares the sdist's metadata in an isolated
  # environment (setuptools, pybind11), which takes a minute or two of its own.
  "$PY" -m pip download --quiet --no-deps --no-binary ur-rtde "ur-rtde==$VERSION" -d "$WORK"
fi
tar xzf "$WORK/ur_rtde-$VERSION.tar.gz" -C "$WORK"
echo "build-ur-rtde: source ready after $((SECONDS - start)) s"
cmake -S "$WORK/ur_rtde-$VERSION" -B "$WORK/build" \
  -DCMAKE_BUILD_TYPE=Release -DPYTHON_BINDINGS=OFF -DEXAMPLES=OFF \
  -DCMAKE_INSTALL_PREFIX="$PREFIX" -DCMAKE_INSTALL_LIBDIR=lib
cmake --build "$WORK/build" -j "$JOBS"
cmake --install "$WORK/build"
[ -e "$PREFIX/lib/librtde.so" ] || { echo "build-ur-rtde: no librtde.so under $PREFIX/lib" >&2; exit 1; }
echo "build-ur-rtde: installed into $PREFIX in $((SECONDS - start)) s"
