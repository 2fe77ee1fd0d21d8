/// @file core/heap.h
/// The process's malloc arenas. glibc gives each thread that allocates an arena of its own,
/// and memory freed in one serves no other: a background writer's buffers then sit beside the
/// simulation's freed scratch instead of in it. A program (the CLI) may ask for one arena;
/// the memory estimate (sim/memory_estimate.h) reads whether it did.
#pragma once

namespace flipsim {

/// One malloc arena for every thread (glibc M_ARENA_MAX 1), unless the environment sets
/// MALLOC_ARENA_MAX itself. Call before any thread starts; returns whether it took effect.
bool use_one_heap_arena();

/// Whether use_one_heap_arena() took effect in this process.
bool one_heap_arena();

}  // namespace flipsim
