/// @file core/heap.h
/// How buffers grow (reserve_tight, resize_tight), and the process's malloc arenas. glibc gives
/// each thread that allocates an arena of its own, and memory freed in one serves no other: a
/// background writer's buffers then sit beside the simulation's freed scratch instead of in it. A program (the CLI) may ask for one arena;
/// the memory estimate (sim/memory_estimate.h) reads whether it did.
#pragma once
#include <cstddef>
#include <type_traits>
#include <vector>

namespace flipsim {

/// Room for n elements: a buffer too small grows to n and a 1/16 more, not to twice the old
/// size as std::vector's resize and insert do. Per-particle arrays grow by a few percent when
/// sources or density control add particles, and doubling left a second copy's worth of every
/// channel unused (at 256³ a GiB). The headroom keeps a slowly growing count from reallocating
/// every call.
template <class T, class A>
void reserve_tight(std::vector<T, A>& v, size_t n) {
    if (n > v.capacity()) v.reserve(n + n / 16);
}
/// v.resize(n) in a buffer grown by reserve_tight.
template <class T, class A>
void resize_tight(std::vector<T, A>& v, size_t n) {
    reserve_tight(v, n);
    v.resize(n);
}
template <class T, class A>
void resize_tight(std::vector<T, A>& v, size_t n, const std::type_identity_t<T>& value) {
    reserve_tight(v, n);
    v.resize(n, value);
}

/// One malloc arena for every thread (glibc M_ARENA_MAX 1), unless the environment sets
/// MALLOC_ARENA_MAX itself. Call before any thread starts; returns whether it took effect.
bool use_one_heap_arena();

/// Whether use_one_heap_arena() took effect in this process.
bool one_heap_arena();

}  // namespace flipsim
