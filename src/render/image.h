/// @file render/image.h
/// 8-bit RGB images for previews and figures: PNG encoding (stb_image_write) and decoding
/// (stb_image), copying one image into another, and text labels (stb_easy_font's glyphs).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace flipsim::render {

struct Rgb8 {
    uint8_t r = 0, g = 0, b = 0;
    bool operator==(const Rgb8&) const = default;
};

struct Image {
    int width = 0, height = 0;
    std::vector<uint8_t> rgb;  ///< row-major from the top row, 3 bytes per pixel

    Image() = default;
    Image(int w, int h, Rgb8 fill = {});
    Rgb8 at(int x, int y) const;
    void set(int x, int y, Rgb8 c);
    bool operator==(const Image&) const = default;
};

/// PNG file bytes. Deterministic: the same pixels give the same bytes.
std::string encode_png(const Image& img);
/// Reads a PNG (any bit depth or channel count stb_image reads, converted to RGB); throws
/// InputError naming the file when it cannot.
Image read_png(const std::string& path);
/// Width and height from a PNG's header without decoding it; false if it is not a PNG.
bool png_size(const std::string& path, int& width, int& height);

/// Copies `src` into `dst` with its top-left corner at (x, y), clipped to dst.
void blit(Image& dst, const Image& src, int x, int y);
/// Text in stb_easy_font's glyphs, `scale` pixels per font unit, its top-left at (x, y).
void draw_text(Image& img, int x, int y, const std::string& text, int scale, Rgb8 color);
/// Width and height in pixels that draw_text covers.
void text_size(const std::string& text, int scale, int& width, int& height);

}  // namespace flipsim::render
