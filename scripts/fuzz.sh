#!/usr/bin/env bash
# Fuzzes the readers of user files with libFuzzer (clang, with ASan + UBSan):
#   scripts/fuzz.sh [SECONDS] [TARGET...]   each target for SECONDS (default 60), two at a time
# Targets: scene (JSON and --set), mesh_obj, mesh_ply, mesh_stl, particles, checkpoint.
# Builds the fuzz binaries in build-san/ (the sanitizer build, scripts/sanitizers.sh), starts
# from the committed seeds in fuzz/corpus/<target>/ and keeps what it finds in
# build-san/corpus/<target>/; a crash or hang is written to build-san/crashes/ and makes the
# script fail. A long run: scripts/fuzz.sh 3600.
# A crash reproducer belongs in fuzz/corpus/<target>/ once fixed: every build replays that
# folder as a test (ctest -R fuzz.replay).
set -euo pipefail
cd "$(dirname "$0")/.."
SECS="${1:-60}"
shift || true
TARGETS=("$@")
((${#TARGETS[@]})) || TARGETS=(scene mesh_obj mesh_ply mesh_stl particles checkpoint)
B=build-san
bash scripts/sanitizers.sh configure-asan
cmake --build $B --target "${TARGETS[@]/#/fuzz_}"
mkdir -p $B/crashes
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

fuzz_one() {  # target: runs it, prints one line, returns non-zero on a crash or hang
    local t="$1" log="$B/fuzz_$1.log"
    mkdir -p "$B/corpus/$t"
    if $B/fuzz/fuzz_"$t" -max_total_time="$SECS" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
        -artifact_prefix="$B/crashes/$t-" "$B/corpus/$t" "fuzz/corpus/$t" >"$log" 2>&1; then
        echo "fuzz $t: $(grep -m1 -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$') executions in ${SECS} s, $(ls "$B/corpus/$t" | wc -l) inputs in the corpus, no crash"
    else
        echo "fuzz $t: FAILED (see $log; the input is in $B/crashes/)" >&2
        grep -E "ERROR|SUMMARY|runtime error" "$log" | head -5 >&2 || true
        return 1
    fi
}

status=0
for ((i = 0; i < ${#TARGETS[@]}; i += 2)); do
    pids=()
    for t in "${TARGETS[@]:i:2}"; do
        fuzz_one "$t" & pids+=($!)
    done
    for p in "${pids[@]}"; do wait "$p" || status=1; done
done
exit $status
