// The readers take paths: each input goes to one file per process, overwritten every time.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

inline std::string fuzz_input_file(const uint8_t* data, size_t size, const std::string& ext) {
    // The name has the same length whatever the process id, so the code a run covers (error
    // messages hold the path) does not depend on it, and a seeded run repeats itself.
    char name[64];
    std::snprintf(name, sizeof name, "/tmp/flipsim_fuzz_%010d", int(getpid()));
    const std::string path = name + ext;
    std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
    return path;
}
