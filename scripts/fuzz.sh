#!/usr/bin/env bash
# Fuzzes the readers of user files with libFuzzer (clang, with ASan + UBSan):
#   scripts/fuzz.sh [SECONDS] [TARGET...]   each target for SECONDS (default 60)
# Targets: scene (JSON and --set), mesh_obj, mesh_ply, mesh_stl, particles, checkpoint.
# Builds in build-fuzz/, starts from the committed seeds in fuzz/corpus/<target>/ and keeps
# what it finds in build-fuzz/corpus/<target>/; a crash or hang is written to
# build-fuzz/crashes/ and makes the script fail. A long run: scripts/fuzz.sh 3600.
# A crash reproducer belongs in fuzz/corpus/<target>/ once fixed: every build replays that
# folder as a test (ctest -R fuzz.replay).
set -euo pipefail
cd "$(dirname "$0")/.."
SECS="${1:-60}"
shift || true
TARGETS=("$@")
((${#TARGETS[@]})) || TARGETS=(scene mesh_obj mesh_ply mesh_stl particles checkpoint)
if [ ! -f build-fuzz/CMakeCache.txt ]; then
    cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DFLIPSIM_FUZZ=ON \
        "-DCMAKE_CXX_FLAGS=-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer" >/dev/null
fi
cmake --build build-fuzz
mkdir -p build-fuzz/crashes
status=0
for t in "${TARGETS[@]}"; do
    mkdir -p "build-fuzz/corpus/$t"
    log="build-fuzz/fuzz_$t.log"
    if build-fuzz/fuzz/fuzz_"$t" -max_total_time="$SECS" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
        -artifact_prefix="build-fuzz/crashes/$t-" "build-fuzz/corpus/$t" "fuzz/corpus/$t" >"$log" 2>&1; then
        echo "fuzz $t: $(grep -m1 -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$') executions in ${SECS} s, $(ls "build-fuzz/corpus/$t" | wc -l) inputs in the corpus, no crash"
    else
        echo "fuzz $t: FAILED (see $log; the input is in build-fuzz/crashes/)" >&2
        grep -E "ERROR|SUMMARY|runtime error" "$log" | head -5 >&2 || true
        status=1
    fi
done
exit $status
