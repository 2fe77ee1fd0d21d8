#!/usr/bin/env bash
# The installed package from a program outside the source tree: installs BUILD into a fresh
# prefix, configures examples/minimal with find_package(flipsim) against it, builds it and runs
# it (3 frames through the API, then a run that on_frame stops after frame 2).
#   check_install.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build="$1" src="$2" work="$3"
rm -rf "$work"
cmake --install "$build" --prefix "$work/prefix" >/dev/null
test -f "$work/prefix/lib/cmake/flipsim/flipsimConfig.cmake"
test -f "$work/prefix/include/flipsim/flipsim.h"
# Only the public headers: nothing of io/, surface/, render/ (OpenVDB and Embree stay inside).
! test -e "$work/prefix/include/io"
cmake -S "$src/examples/minimal" -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$work/prefix" >/dev/null
cmake --build "$work/build" >/dev/null
# The program finds libflipsim.so through its RPATH into the prefix (CMake's default for a build tree).
"$work/build/flipsim_minimal" "$work/out" | tee "$work/log.txt"
grep -q "^frame 3 " "$work/log.txt"
grep -q "exit 3" "$work/log.txt"
test -f "$work/out/particles/frame_0002.ply"
test ! -e "$work/out/particles/frame_0003.ply"
ls "$work/out/checkpoint/" | grep -q "frame_0002"
echo "check_install: the installed package builds and runs a program"
