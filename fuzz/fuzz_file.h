// The readers take paths: each input goes to one file per process, overwritten every time.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <string>

inline std::string fuzz_input_file(const uint8_t* data, size_t size, const std::string& ext) {
    const std::string path = "/tmp/flipsim_fuzz_" + std::to_string(getpid()) + ext;
    std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
    return path;
}
