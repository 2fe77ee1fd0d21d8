/// @file simd/simd.h
/// The switch between the vectorized particle kernels (simd/particle_kernels_hwy.cpp, Google
/// Highway with run-time dispatch: one baseline x86-64 binary runs AVX-512, AVX2 or SSE4 code,
/// whichever the processor has) and the scalar reference code they were checked against.
///
/// On by default. `FLIPSIM_SIMD=0` in the environment, set_simd_enabled(false), or a build
/// with -DFLIPSIM_SIMD=OFF selects the scalar reference. Both are deterministic for any thread
/// count; they differ from each other by float round-off (the kernels compute in single
/// precision and with fused multiply-adds where the processor has them), so a run and its
/// resume must use the same setting to agree bit for bit.
#pragma once
#include <string>
#include <vector>

namespace flipsim {

/// Whether the particle stages use the vectorized kernels.
bool simd_enabled();
/// Selects the kernels (true) or the scalar reference (false); false only in a build without them.
void set_simd_enabled(bool on);
/// The instruction set the kernels run with, e.g. "AVX3" (AVX-512) or "AVX2"; "scalar" when off.
const char* simd_target();
/// The instruction sets the kernels were compiled for that this processor runs, best first
/// (empty in a build without them).
std::vector<std::string> simd_targets();
/// For tests: the kernels run with simd_targets()[k] from now on; k < 0 restores the best.
void select_simd_target(int k);
/// The command line's reading of FLIPSIM_SIMD beyond on and off: an instruction set's name, as
/// simd_targets() lists them (any case, e.g. `AVX2` on a processor with AVX-512), selects that
/// one. Returns a message for a name this build and processor do not run, else "".
std::string apply_simd_environment();

}  // namespace flipsim
