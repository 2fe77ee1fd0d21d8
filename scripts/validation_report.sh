#!/usr/bin/env bash
# The validation report: builds flipsim (Release, in build/ or FLIPSIM_BUILD_DIR), runs every case
# of the validation suite (tests/validation/validation.cpp) and writes docs/validation.md with a
# table and a plot per case (docs/validation/*.png). Exit status 1 when a case misses its bound.
# Needs what `bash scripts/setup.sh` installs (python3-matplotlib for the plots). About 2 minutes
# on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
B="${FLIPSIM_BUILD_DIR:-build}"
[ -f "$B/CMakeCache.txt" ] || cmake -S . -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$B" --parallel "$(nproc)" --target flipsim_validation
rm -rf "$B/validation"
status=0
"$B/tests/flipsim_validation" --out "$B/validation" all || status=$?
machine="$(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores, $(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1048576)) GiB; $(. /etc/os-release && echo "$PRETTY_NAME"), $(c++ --version | head -1); $(date -u +%Y-%m-%d)"
/usr/bin/python3 scripts/validation_report.py "$B/validation" docs/validation.md --machine "$machine" || status=1
exit $status
