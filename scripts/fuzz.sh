#!/usr/bin/env bash
# Fuzzes the readers of user files with libFuzzer (clang, with ASan + UBSan), two targets at a time.
#   scripts/fuzz.sh [SECONDS] [TARGET...]        the open-ended campaign: each target for SECONDS
#                                                (default 60); a long run: scripts/fuzz.sh 3600
#   scripts/fuzz.sh --runs N [--seed S] [TARGET...]
#                                                the reproducible check CI runs: each target from
#                                                its committed seeds alone, for N inputs from a
#                                                fixed seed (default 1), so a commit gets the same
#                                                verdict every time, on any machine
# Targets: scene (JSON and --set), mesh_obj, mesh_ply, mesh_stl, particles, checkpoint,
# surface_ply, surface_obj (the surface meshes `flipsim render` reads).
# Builds the fuzz binaries in build-san/ (the sanitizer build, scripts/sanitizers.sh). The
# campaign starts from the committed seeds in fuzz/corpus/<target>/ and what earlier campaigns
# found, and keeps what it finds in build-san/corpus/<target>/; the check starts from the seeds
# in a fresh build-san/fuzz-check/<target>/ each time. A crash or hang is written to
# build-san/crashes/ and makes the script fail.
# A crash reproducer belongs in fuzz/corpus/<target>/ once fixed: every build replays that
# folder as a test (ctest -R fuzz.replay), each input held to 1 s.
set -euo pipefail
cd "$(dirname "$0")/.."
SECS=60 RUNS="" SEED=1
while (($#)); do
    case "$1" in
    --runs) RUNS="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    [0-9]*) SECS="$1"; shift ;;
    *) break ;;
    esac
done
TARGETS=("$@")
((${#TARGETS[@]})) || TARGETS=(scene mesh_obj mesh_ply mesh_stl particles checkpoint surface_ply surface_obj whitewater)
B=build-san
bash scripts/sanitizers.sh configure-asan
cmake --build $B --target "${TARGETS[@]/#/fuzz_}"
mkdir -p $B/crashes
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

fuzz_one() {  # target: runs it, prints one line, returns non-zero on a crash or hang
    local t="$1" log="$B/fuzz_$1.log" corpus budget
    if [ -n "$RUNS" ]; then
        # No time enters the check: a fixed seed and input count, a corpus that starts as the
        # seeds, no reloading of it. Without comparison tracing (-use_cmp=0): the operands it
        # records made two identical runs differ now and then when the machine was loaded
        # (3 of 6 pairs of mesh_obj runs); without it, every pair of runs of every target
        # gave the same inputs and coverage. The timeout only catches a hang (a reader slower
        # than it should be shows up in the replay test, which holds every seed to 1 s).
        corpus="$B/fuzz-check/$t"
        rm -rf "$corpus" && mkdir -p "$corpus"
        budget=(-seed="$SEED" -runs="$RUNS" -reload=0 -use_cmp=0 -timeout=25)
    else
        corpus="$B/corpus/$t"
        mkdir -p "$corpus"
        budget=(-max_total_time="$SECS" -timeout=10)
    fi
    if $B/fuzz/fuzz_"$t" "${budget[@]}" -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$B/crashes/$t-" "$corpus" "fuzz/corpus/$t" >"$log" 2>&1; then
        local runs cov
        runs=$(grep -m1 -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$')
        cov=$(grep -o 'cov: [0-9]* ft: [0-9]*' "$log" | tail -n1)
        if [ -n "$RUNS" ]; then
            echo "fuzz $t: $runs inputs from seed $SEED, $cov, $(ls "$corpus" | wc -l) new inputs kept, no crash"
        else
            echo "fuzz $t: $runs executions in ${SECS} s, $cov, $(ls "$corpus" | wc -l) inputs in the corpus, no crash"
        fi
    else
        echo "fuzz $t: FAILED (see $log; the input is in $B/crashes/)" >&2
        grep -E "ERROR|SUMMARY|runtime error|Test unit written" "$log" | head -5 >&2 || true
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
