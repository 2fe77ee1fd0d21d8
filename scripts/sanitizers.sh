#!/usr/bin/env bash
# The whole test suite (without the long "slow" label) under AddressSanitizer and
# UndefinedBehaviorSanitizer, in build-asan/ (gcc; about 10 minutes to build on 2 cores).
# The fuzz corpora replay as tests there too (ctest -R fuzz.replay), so this also checks that
# they replay clean under ASan + UBSan.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build-asan/CMakeCache.txt ]; then
    cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFLIPSIM_BUILD_BENCH=OFF \
        "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" >/dev/null
fi
cmake --build build-asan
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ASAN_OPTIONS=detect_leaks=1 \
    ctest --test-dir build-asan --output-on-failure --parallel "$(nproc)" -LE "slow|clients"
