#include "render/image.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

#include "flipsim/core/error.h"

// The stb implementations are compiled in stb_impl.cpp (without this project's warnings);
// stb_easy_font is all static functions.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wconversion"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop
#include <stb_image.h>
#include <stb_image_write.h>

namespace flipsim::render {

Image::Image(int w, int h, Rgb8 fill) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3) {
    for (size_t i = 0; i < rgb.size(); i += 3) {
        rgb[i] = fill.r;
        rgb[i + 1] = fill.g;
        rgb[i + 2] = fill.b;
    }
}

Rgb8 Image::at(int x, int y) const {
    const size_t i = (size_t(y) * size_t(width) + size_t(x)) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

void Image::set(int x, int y, Rgb8 c) {
    const size_t i = (size_t(y) * size_t(width) + size_t(x)) * 3;
    rgb[i] = c.r;
    rgb[i + 1] = c.g;
    rgb[i + 2] = c.b;
}

std::string encode_png(const Image& img) {
    std::string out;
    auto sink = [](void* ctx, void* data, int size) { static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(size)); };
    if (!stbi_write_png_to_func(sink, &out, img.width, img.height, 3, img.rgb.data(), img.width * 3))
        throw std::runtime_error("PNG encoding failed");
    return out;
}

Image read_png(const std::string& path) {
    int w = 0, h = 0, n = 0;
    unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 3);
    if (!data) throw InputError(path, "", std::string("cannot read as a PNG image: ") + stbi_failure_reason());
    Image img;
    img.width = w;
    img.height = h;
    img.rgb.assign(data, data + size_t(w) * size_t(h) * 3);
    stbi_image_free(data);
    return img;
}

bool png_size(const std::string& path, int& width, int& height) {
    std::ifstream f(path, std::ios::binary);
    unsigned char b[24];
    if (!f.read(reinterpret_cast<char*>(b), sizeof b)) return false;
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (std::memcmp(b, sig, 8) != 0 || std::memcmp(b + 12, "IHDR", 4) != 0) return false;
    auto be32 = [&](int at) { return int(b[at]) << 24 | int(b[at + 1]) << 16 | int(b[at + 2]) << 8 | int(b[at + 3]); };
    width = be32(16);
    height = be32(20);
    return true;
}

void blit(Image& dst, const Image& src, int x, int y) {
    const int x0 = std::max(0, x), x1 = std::min(dst.width, x + src.width);
    if (x0 >= x1) return;
    for (int sy = 0; sy < src.height; ++sy) {
        const int dy = y + sy;
        if (dy < 0 || dy >= dst.height) continue;
        std::memcpy(&dst.rgb[(size_t(dy) * size_t(dst.width) + size_t(x0)) * 3],
                    &src.rgb[(size_t(sy) * size_t(src.width) + size_t(x0 - x)) * 3], size_t(x1 - x0) * 3);
    }
}

namespace {

/// stb_easy_font's quads (4 vertices of x, y, z, colour; 16 bytes each) for the text.
std::vector<float> glyph_quads(const std::string& text, int& quads) {
    std::vector<float> buf(text.size() * 270 + 64);  // the font uses at most ~270 floats a glyph
    quads = stb_easy_font_print(0, 0, const_cast<char*>(text.c_str()), nullptr, buf.data(), int(buf.size() * sizeof(float)));
    return buf;
}

}  // namespace

void text_size(const std::string& text, int scale, int& width, int& height) {
    width = stb_easy_font_width(const_cast<char*>(text.c_str())) * scale;
    height = stb_easy_font_height(const_cast<char*>(text.c_str())) * scale;
}

void draw_text(Image& img, int x, int y, const std::string& text, int scale, Rgb8 color) {
    int quads = 0;
    const std::vector<float> q = glyph_quads(text, quads);
    for (int n = 0; n < quads; ++n) {
        const float* v = &q[size_t(n) * 16];  // 4 vertices, 4 floats each; corners 0 and 2 span it
        const int qx0 = x + int(std::lround(v[0] * float(scale))), qy0 = y + int(std::lround(v[1] * float(scale)));
        const int qx1 = x + int(std::lround(v[8] * float(scale))), qy1 = y + int(std::lround(v[9] * float(scale)));
        for (int py = std::max(0, qy0); py < std::min(img.height, qy1); ++py)
            for (int px = std::max(0, qx0); px < std::min(img.width, qx1); ++px) img.set(px, py, color);
    }
}

}  // namespace flipsim::render
