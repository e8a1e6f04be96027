#include "vx/codec/png.h"

#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include <png.h>

namespace vx {
namespace {

struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
};

/// libpng reports errors by longjmp to png_jmpbuf; its message is kept here for our exception.
/// (No C++ exception may cross libpng's C frames.) Only trivially destructible locals live between
/// each setjmp and the libpng calls below it.
struct ErrorSink {
    std::string message = "unknown libpng error";
};

[[noreturn]] void pngError(png_structp png, png_const_charp message) {
    if (auto* sink = static_cast<ErrorSink*>(png_get_error_ptr(png))) sink->message = message;
    png_longjmp(png, 1);
}

void pngWarning(png_structp, png_const_charp) {}

}  // namespace

void writePng(const std::filesystem::path& file, const Image8& image) {
    if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
        image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * image.channels)
        throw std::runtime_error(file.string() + ": invalid image to write");
    std::unique_ptr<std::FILE, FileCloser> f(std::fopen(file.c_str(), "wb"));
    if (!f) throw std::runtime_error(file.string() + ": cannot open for writing");
    ErrorSink sink;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &sink, pngError, pngWarning);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) throw std::runtime_error(file.string() + ": out of memory for PNG");
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        throw std::runtime_error(file.string() + ": cannot write PNG: " + sink.message);
    }
    {
        png_init_io(png, f.get());
        const int type = image.channels == 1   ? PNG_COLOR_TYPE_GRAY
                         : image.channels == 2 ? PNG_COLOR_TYPE_GRAY_ALPHA
                         : image.channels == 3 ? PNG_COLOR_TYPE_RGB
                                               : PNG_COLOR_TYPE_RGBA;
        png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
                     type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
        png_write_info(png, info);
        const std::size_t stride = static_cast<std::size_t>(image.width) * image.channels;
        for (int y = 0; y < image.height; ++y)
            png_write_row(png, image.pixels.data() + stride * static_cast<std::size_t>(y));
        png_write_end(png, nullptr);
    }
    png_destroy_write_struct(&png, &info);
    if (std::fflush(f.get()) != 0) throw std::runtime_error(file.string() + ": write failed (disk full?)");
}

Image8 readPng(const std::filesystem::path& file) {
    std::unique_ptr<std::FILE, FileCloser> f(std::fopen(file.c_str(), "rb"));
    if (!f) throw std::runtime_error(file.string() + ": cannot open");
    ErrorSink sink;
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &sink, pngError, pngWarning);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) throw std::runtime_error(file.string() + ": out of memory for PNG");
    Image8 img;
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, nullptr);
        throw std::runtime_error(file.string() + ": cannot read PNG: " + sink.message);
    }
    {
        png_init_io(png, f.get());
        png_read_info(png, info);
        png_set_expand(png);
        png_set_strip_16(png);
        png_read_update_info(png, info);
        img.width = static_cast<int>(png_get_image_width(png, info));
        img.height = static_cast<int>(png_get_image_height(png, info));
        img.channels = png_get_channels(png, info);
        img.pixels.resize(static_cast<std::size_t>(img.width) * img.height * img.channels);
        const std::size_t stride = static_cast<std::size_t>(img.width) * img.channels;
        for (int y = 0; y < img.height; ++y) png_read_row(png, img.pixels.data() + stride * static_cast<std::size_t>(y), nullptr);
    }
    png_destroy_read_struct(&png, &info, nullptr);
    return img;
}

Image8 overBlackRgb8(const std::vector<float>& rgba, int width, int height) {
    const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    if (rgba.size() != n * 4) throw std::invalid_argument("frame size does not match width × height × 4");
    Image8 img{width, height, 3, std::vector<std::uint8_t>(n * 3)};
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) {
            const float v = rgba[i * 4 + static_cast<std::size_t>(c)];
            const float q = std::nearbyint((v != v ? 0.0f : std::fmin(std::fmax(v, 0.0f), 1.0f)) * 255.0f);
            img.pixels[i * 3 + static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(q);
        }
    return img;
}

}  // namespace vx
