#!/usr/bin/env bash
# The sanitizer checks that `scripts/setup.sh test` (and so CI) runs after the release suite:
#   1. build-san/: the whole project and its tests with clang under AddressSanitizer and
#      UndefinedBehaviorSanitizer, plus the libFuzzer binaries; runs the suite without the long
#      "slow" and the "clients" labels, and without "python" and "install" (an uninstrumented
#      python3 or g++ program cannot load the instrumented module or library; the C++ tests
#      cover the paths they drive, e.g. set_particles). The fuzz corpora replay there too
#      (ctest -R fuzz.replay).
#   2. a reproducible libFuzzer check of each target (two at a time): FLIPSIM_FUZZ_RUNS inputs
#      (default 60000) from a fixed seed, starting from the committed seeds alone, so that a
#      commit gets the same verdict on every run and machine (scripts/fuzz.sh --runs).
#      FLIPSIM_FUZZ_SECONDS=S runs the open-ended, time-based campaign instead.
#   3. build-tsan/: the solver core and its tests under ThreadSanitizer; runs the determinism
#      and parallel-stage tests (FLIPSIM_TSAN_FILTER).
# Usage: scripts/sanitizers.sh [asan|fuzz|tsan ...]   (default: all three, in that order;
#        configure-asan only configures build-san/, for scripts/fuzz.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=("$@")
((${#STEPS[@]})) || STEPS=(asan fuzz tsan)
JOBS="$(nproc)"
# -O2 (the suite's physics tests run 2-3x longer at -O1) with line tables only for the traces.
COMMON=(-G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DFLIPSIM_BUILD_BENCH=OFF
        -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only")
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0
TSAN_TESTS='Team.*:Simd.*:Multigrid.VectorizedSmootherGivesBitwiseTheScalarProjection:*ThreadCount*:*Deterministic*:Checkpoint.*:Transfer.*:LevelSet.*:Surface.*:Project.DivergenceAfterProjectionIsAtSolverTolerance:Project.AirFreeRegionsArePinnedAtTheirLowestUnknown:Solids.MovingObstacleProjectionIsDivergenceFree:DensityControl.ThinsAndReseedsExactlyToTheBounds'
export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1

for step in "${STEPS[@]}"; do
    start=$SECONDS
    case "$step" in
    configure-asan)
        [ -f build-san/CMakeCache.txt ] || cmake -S . -B build-san "${COMMON[@]}" -DFLIPSIM_FUZZ=ON \
            "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -fsanitize-ignorelist=$PWD/cmake/sanitizer_ignore.txt" >/dev/null
        continue
        ;;
    asan)
        bash "$0" configure-asan
        cmake --build build-san --parallel "$JOBS"
        ctest --test-dir build-san --output-on-failure --parallel "$JOBS" -LE "slow|clients|validation|python|install"
        ;;
    fuzz)
        if [ -n "${FLIPSIM_FUZZ_SECONDS:-}" ]; then
            bash scripts/fuzz.sh "$FLIPSIM_FUZZ_SECONDS"
        else
            bash scripts/fuzz.sh --runs "${FLIPSIM_FUZZ_RUNS:-60000}" --seed 1
        fi
        ;;
    tsan)
        [ -f build-tsan/CMakeCache.txt ] || cmake -S . -B build-tsan "${COMMON[@]}" -DFLIPSIM_CORE_ONLY=ON \
            "-DCMAKE_CXX_FLAGS=-fsanitize=thread" >/dev/null
        cmake --build build-tsan --parallel "$JOBS"
        # Every test that runs a stage at several thread counts, and the stage tests; the whole
        # core suite takes about 12 minutes under TSan (FLIPSIM_TSAN_FILTER='*' runs it).
        # Without address randomization (setarch -R): TSan's shadow mapping now and then
        # collides with a randomized mapping on kernels with many random bits, and the binary
        # dies with a SEGV before main (seen once in four starts on the development VM).
        NORAND=()
        setarch "$(uname -m)" -R true 2>/dev/null && NORAND=(setarch "$(uname -m)" -R)
        "${NORAND[@]}" build-tsan/tests/flipsim_tests --gtest_brief=1 --gtest_filter="${FLIPSIM_TSAN_FILTER:-$TSAN_TESTS}"
        ;;
    *) echo "usage: scripts/sanitizers.sh [asan|fuzz|tsan|configure-asan ...]" >&2; exit 2 ;;
    esac
    echo "sanitizers: $step passed in $((SECONDS - start)) s"
done
