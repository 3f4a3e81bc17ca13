#!/usr/bin/env bash
# Builds the ur_rtde 1.6.5 C++ library for shelfbot's `ur-rtde` cargo feature.
#
# The PyPI wheel ships librtde.so without headers, so this takes the C++ source from the PyPI
# sdist, installs cmake and Boost (system, thread, program_options) from Debian, and builds and
# installs into a prefix (about 13 minutes on 2 cores). Then:
#
#   UR_RTDE_PREFIX=<prefix> cargo build --features ur-rtde
#   UR_RTDE_PREFIX=<prefix> LD_LIBRARY_PATH=<prefix>/lib cargo test --features ur-rtde --test drivers_ur_rtde
#
# Usage: scripts/build-ur-rtde.sh [PREFIX]   (default: target/ur-rtde; JOBS=N for parallelism)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PREFIX=${1:-${UR_RTDE_PREFIX:-$ROOT/target/ur-rtde}}
JOBS=${JOBS:-2}
PY=${PYTHON:-python3}

if [ -f "$PREFIX/include/ur_rtde/rtde_control_interface.h" ] && ls "$PREFIX"/lib*/librtde.so >/dev/null 2>&1; then
  echo "build-ur-rtde: already installed in $PREFIX"
  exit 0
fi

need=()
command -v cmake >/dev/null || need+=(cmake)
command -v c++ >/dev/null || need+=(g++)
[ -e /usr/include/boost/system/error_code.hpp ] || need+=(libboost-system-dev)
[ -e /usr/include/boost/thread.hpp ] || need+=(libboost-thread-dev)
[ -e /usr/include/boost/program_options.hpp ] || need+=(libboost-program-options-dev)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  echo "build-ur-rtde: installing ${need[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

WORK=$(mktemp -d "${TMPDIR:-/tmp}/ur-rtde-build.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
"$PY" -m pip download --quiet --no-deps --no-binary ur-rtde ur-rtde==1.6.5 -d "$WORK"
tar xzf "$WORK"/ur_rtde-1.6.5.tar.gz -C "$WORK"
cmake -S "$WORK/ur_rtde-1.6.5" -B "$WORK/build" \
  -DCMAKE_BUILD_TYPE=Release -DPYTHON_BINDINGS=OFF -DEXAMPLES=OFF \
  -DCMAKE_INSTALL_PREFIX="$PREFIX" -DCMAKE_INSTALL_LIBDIR=lib
cmake --build "$WORK/build" -j "$JOBS"
cmake --install "$WORK/build"
echo "build-ur-rtde: installed into $PREFIX"
