#pragma once
/// @file png.h
/// PNG files through libpng, and the conversion of a rendered frame to 8-bit pixels.
/// Host only.

#include <cstdint>
#include <filesystem>
#include <vector>

namespace vx {

/// An 8-bit image, row 0 at the top, `channels` interleaved (1 grey, 3 RGB, 4 RGBA).
struct Image8 {
    int width = 0, height = 0, channels = 0;
    std::vector<std::uint8_t> pixels;
};

/// Writes `image` as PNG. Throws std::runtime_error naming the file on failure.
void writePng(const std::filesystem::path& file, const Image8& image);
/// Reads a PNG (converted to 8-bit; grey, RGB or RGBA as stored). Throws std::runtime_error.
Image8 readPng(const std::filesystem::path& file);

/// A pre-multiplied float RGBA frame (W·H·4, row 0 first) composited over black: the RGB of a
/// pre-multiplied colour over black is the colour itself. Rounded to nearest, clamped to [0, 255].
Image8 overBlackRgb8(const std::vector<float>& rgbaPremultiplied, int width, int height);

}  // namespace vx
