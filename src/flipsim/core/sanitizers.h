/// @file core/sanitizers.h
/// FLIPSIM_ASAN / FLIPSIM_TSAN are 1 in an AddressSanitizer / ThreadSanitizer build, with gcc
/// (__SANITIZE_*__) or clang (__has_feature), and 0 otherwise.
#pragma once

#if defined(__SANITIZE_ADDRESS__)
#define FLIPSIM_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FLIPSIM_ASAN 1
#endif
#endif
#ifndef FLIPSIM_ASAN
#define FLIPSIM_ASAN 0
#endif

#if defined(__SANITIZE_THREAD__)
#define FLIPSIM_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define FLIPSIM_TSAN 1
#endif
#endif
#ifndef FLIPSIM_TSAN
#define FLIPSIM_TSAN 0
#endif
