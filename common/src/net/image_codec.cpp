#include "vx/net/image_codec.h"

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstring>
#include <exception>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>

#include <png.h>
#include <turbojpeg.h>
#include <zstd.h>

#include "vx/core/thread_pool.h"

namespace vx::net {

std::vector<std::uint8_t> quantizeRgba8(std::span<const float> rgba) {
    std::vector<std::uint8_t> out(rgba.size());
    for (std::size_t i = 0; i < rgba.size(); ++i) {
        const float v = rgba[i];
        const float q = std::nearbyint((v != v ? 0.0f : std::fmin(std::fmax(v, 0.0f), 1.0f)) * 255.0f);
        out[i] = static_cast<std::uint8_t>(q);
    }
    return out;
}

Image8 rgbOverBlack(const std::vector<std::uint8_t>& rgba8, int width, int height) {
    const std::size_t n = std::size_t(width) * std::size_t(height);
    if (rgba8.size() != n * 4) throw std::invalid_argument("RGBA8 size does not match width × height");
    Image8 img{width, height, 3, std::vector<std::uint8_t>(n * 3)};
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t c = 0; c < 3; ++c) img.pixels[i * 3 + c] = rgba8[i * 4 + c];
    return img;
}

namespace {

// One turbojpeg handle per thread: tjInit* is ~µs but not free, and handles are not thread-safe.
struct TjHandle {
    tjhandle h;
    explicit TjHandle(bool compress) : h(compress ? tjInitCompress() : tjInitDecompress()) {
        if (!h) throw std::runtime_error("libjpeg-turbo: cannot create a handle");
    }
    ~TjHandle() { tjDestroy(h); }
    TjHandle(const TjHandle&) = delete;
    TjHandle& operator=(const TjHandle&) = delete;
};

}  // namespace

namespace {

int jpegSubsampling(int quality) { return quality >= 90 ? TJSAMP_444 : TJSAMP_420; }

/// JPEG of `rows` rows of an RGBA8 frame `width` pixels wide starting at `first`.
std::vector<std::uint8_t> compressRows(const std::uint8_t* first, int width, int rows, int quality) {
    thread_local TjHandle tj(true);
    unsigned char* buf = nullptr;
    unsigned long size = 0;
    // Pre-multiplied RGB is the image over black; TJPF_RGBX ignores the α byte.
    if (tjCompress2(tj.h, first, width, width * 4, rows, TJPF_RGBX, &buf, &size, jpegSubsampling(quality),
                    quality, TJFLAG_FASTDCT) != 0) {
        const std::string why = tjGetErrorStr2(tj.h);
        tjFree(buf);
        throw std::runtime_error("JPEG encoding failed: " + why);
    }
    std::vector<std::uint8_t> out(buf, buf + size);
    tjFree(buf);
    return out;
}

/// Decodes a JPEG of exactly width × rows into `dst` (RGBA8, pitch width · 4).
void decompressRows(std::span<const std::uint8_t> data, std::uint8_t* dst, int width, int rows) {
    thread_local TjHandle tj(false);
    int w = 0, h = 0, subsamp = 0, colorspace = 0;
    if (tjDecompressHeader3(tj.h, data.data(), static_cast<unsigned long>(data.size()), &w, &h,
                            &subsamp, &colorspace) != 0)
        throw std::runtime_error(std::string("not a JPEG image: ") + tjGetErrorStr2(tj.h));
    if (w != width || h != rows)
        throw std::runtime_error("the JPEG is " + std::to_string(w) + "x" + std::to_string(h) +
                                 ", expected " + std::to_string(width) + "x" + std::to_string(rows));
    if (tjDecompress2(tj.h, data.data(), static_cast<unsigned long>(data.size()), dst, w, w * 4, h,
                      TJPF_RGBA, TJFLAG_FASTDCT) != 0)
        throw std::runtime_error(std::string("JPEG decoding failed: ") + tjGetErrorStr2(tj.h));
}

/// Runs fn(0 … count − 1) on the pool, or in this thread without one; rethrows the first error.
void forEachStrip(ThreadPool* pool, int count, const std::function<void(int)>& fn) {
    if (!pool || count <= 1) {
        for (int i = 0; i < count; ++i) fn(i);
        return;
    }
    std::mutex m;
    std::exception_ptr error;
    pool->parallelFor(count, [&](int i) {
        try {
            fn(i);
        } catch (...) {
            std::lock_guard<std::mutex> lock(m);
            if (!error) error = std::current_exception();
        }
    });
    if (error) std::rethrow_exception(error);
}

}  // namespace

std::vector<std::uint8_t> encodeJpeg(const std::vector<std::uint8_t>& rgba8, int width, int height,
                                     int quality) {
    if (rgba8.size() != std::size_t(width) * std::size_t(height) * 4)
        throw std::invalid_argument("RGBA8 size does not match width × height");
    return compressRows(rgba8.data(), width, height, quality);
}

std::vector<std::uint8_t> decodeJpeg(std::span<const std::uint8_t> data, int width, int height) {
    if (width <= 0 || height <= 0) throw std::runtime_error("a JPEG frame of no pixels");
    std::vector<std::uint8_t> out(std::size_t(width) * std::size_t(height) * 4);
    decompressRows(data, out.data(), width, height);
    return out;
}

std::vector<std::uint32_t> jpegStripRows(int height, int strips, int quality) {
    const int mcuRows = jpegSubsampling(quality) == TJSAMP_420 ? 16 : 8;
    strips = std::clamp(strips, 1, kMaxJpegStrips);
    strips = std::max(1, std::min(strips, height / kMinJpegStripRows));
    // Equal strips rounded up to whole MCU rows; the last takes what is left.
    const int rows = (height + strips - 1) / strips;
    const int stripRows = (rows + mcuRows - 1) / mcuRows * mcuRows;
    std::vector<std::uint32_t> out;
    for (int y = 0; y < height; y += stripRows) out.push_back(std::uint32_t(std::min(stripRows, height - y)));
    return out;
}

JpegStrips encodeJpegStrips(const std::vector<std::uint8_t>& rgba8, int width, int height,
                            int quality, int strips, ThreadPool* pool) {
    if (width <= 0 || height <= 0 || rgba8.size() != std::size_t(width) * std::size_t(height) * 4)
        throw std::invalid_argument("RGBA8 size does not match width × height");
    JpegStrips out;
    out.stripRows = jpegStripRows(height, strips, quality);
    const int n = int(out.stripRows.size());
    std::vector<std::size_t> firstRow(std::size_t(n), 0);
    for (int i = 1; i < n; ++i) firstRow[std::size_t(i)] = firstRow[std::size_t(i - 1)] + out.stripRows[std::size_t(i - 1)];
    std::vector<std::vector<std::uint8_t>> parts(static_cast<std::size_t>(n));
    forEachStrip(pool, n, [&](int i) {
        parts[std::size_t(i)] = compressRows(rgba8.data() + firstRow[std::size_t(i)] * std::size_t(width) * 4, width,
                                             int(out.stripRows[std::size_t(i)]), quality);
    });
    for (const auto& p : parts) {
        out.stripBytes.push_back(std::uint32_t(p.size()));
        out.bytes.insert(out.bytes.end(), p.begin(), p.end());
    }
    return out;
}

std::vector<std::uint8_t> decodeJpegStrips(std::span<const std::uint8_t> data,
                                           std::span<const std::uint32_t> stripBytes,
                                           std::span<const std::uint32_t> stripRows, int width,
                                           int height, ThreadPool* pool) {
    if (width <= 0 || height <= 0) throw std::runtime_error("a JPEG frame of no pixels");
    if (stripBytes.empty() || stripBytes.size() != stripRows.size() || stripBytes.size() > std::size_t(kMaxJpegStrips))
        throw std::runtime_error("the JPEG strips' lengths and rows do not match (" + std::to_string(stripBytes.size()) +
                                 " and " + std::to_string(stripRows.size()) + " of at most " +
                                 std::to_string(kMaxJpegStrips) + ")");
    std::uint64_t bytes = 0, rows = 0;
    for (std::size_t i = 0; i < stripBytes.size(); ++i) {
        bytes += stripBytes[i];
        rows += stripRows[i];
        if (stripRows[i] == 0) throw std::runtime_error("a JPEG strip of no rows");
    }
    if (bytes != data.size())
        throw std::runtime_error("the JPEG strips' lengths add up to " + std::to_string(bytes) + " bytes, not the " +
                                 std::to_string(data.size()) + " sent");
    if (rows != std::uint64_t(height))
        throw std::runtime_error("the JPEG strips' rows add up to " + std::to_string(rows) + ", not the height " +
                                 std::to_string(height));
    const std::size_t n = stripBytes.size();
    std::vector<std::size_t> offset(n, 0), firstRow(n, 0);
    for (std::size_t i = 1; i < n; ++i) {
        offset[i] = offset[i - 1] + stripBytes[i - 1];
        firstRow[i] = firstRow[i - 1] + stripRows[i - 1];
    }
    std::vector<std::uint8_t> out(std::size_t(width) * std::size_t(height) * 4);
    forEachStrip(pool, int(n), [&](int k) {
        const std::size_t i = std::size_t(k);
        decompressRows(data.subspan(offset[i], stripBytes[i]), out.data() + firstRow[i] * std::size_t(width) * 4,
                       width, int(stripRows[i]));
    });
    return out;
}

namespace {

void pngWrite(png_structp png, png_bytep data, png_size_t length) {
    auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
    out->insert(out->end(), data, data + length);
}
void pngFlush(png_structp) {}

struct PngReadState {
    std::span<const std::uint8_t> data;
    std::size_t pos = 0;
};

void pngRead(png_structp png, png_bytep dst, png_size_t length) {
    auto* s = static_cast<PngReadState*>(png_get_io_ptr(png));
    if (length > s->data.size() - s->pos) png_error(png, "truncated PNG");
    std::memcpy(dst, s->data.data() + s->pos, length);
    s->pos += length;
}

void pngErrorFn(png_structp png, png_const_charp msg) {
    auto* why = static_cast<std::string*>(png_get_error_ptr(png));
    if (why) *why = msg;
    png_longjmp(png, 1);
}
void pngWarnFn(png_structp, png_const_charp) {}

}  // namespace

std::vector<std::uint8_t> encodePngRgba(const std::vector<std::uint8_t>& rgba8, int width,
                                        int height) {
    if (rgba8.size() != std::size_t(width) * std::size_t(height) * 4)
        throw std::invalid_argument("RGBA8 size does not match width × height");
    std::string why;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &why, pngErrorFn, pngWarnFn);
    if (!png) throw std::runtime_error("libpng: cannot create a writer");
    png_infop info = png_create_info_struct(png);
    std::vector<std::uint8_t> out;
    std::vector<png_const_bytep> rows(static_cast<std::size_t>(height));
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        throw std::runtime_error("PNG encoding failed: " + why);
    }
    png_set_write_fn(png, &out, pngWrite, pngFlush);
    png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
                 PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    // Level 1 with the Sub filter: ~3× faster than the default and within ~15% of its size on
    // rendered CT frames (large black borders).
    png_set_compression_level(png, 1);
    png_set_filter(png, 0, PNG_FILTER_SUB);
    for (int y = 0; y < height; ++y)
        rows[std::size_t(y)] = rgba8.data() + std::size_t(y) * std::size_t(width) * 4;
    png_write_info(png, info);
    png_write_rows(png, const_cast<png_bytepp>(rows.data()), static_cast<png_uint_32>(height));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return out;
}

std::vector<std::uint8_t> decodePngRgba(std::span<const std::uint8_t> data, int width, int height) {
    if (data.size() < 8 || png_sig_cmp(data.data(), 0, 8) != 0)
        throw std::runtime_error("not a PNG image");
    std::string why;
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &why, pngErrorFn, pngWarnFn);
    if (!png) throw std::runtime_error("libpng: cannot create a reader");
    png_infop info = png_create_info_struct(png);
    PngReadState state{data, 0};
    std::vector<std::uint8_t> out;
    std::vector<png_bytep> rows;
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &info, nullptr);
        throw std::runtime_error("PNG decoding failed: " + why);
    }
    png_set_read_fn(png, &state, pngRead);
    png_read_info(png, info);
    const auto w = png_get_image_width(png, info);
    const auto h = png_get_image_height(png, info);
    if (png_get_color_type(png, info) != PNG_COLOR_TYPE_RGBA || png_get_bit_depth(png, info) != 8 ||
        w != static_cast<png_uint_32>(width) || h != static_cast<png_uint_32>(height))
        png_error(png, "not an 8-bit RGBA PNG of the expected size");
    out.resize(std::size_t(w) * h * 4);
    rows.resize(h);
    for (png_uint_32 y = 0; y < h; ++y) rows[y] = out.data() + std::size_t(y) * w * 4;
    png_read_image(png, rows.data());
    png_read_end(png, nullptr);
    png_destroy_read_struct(&png, &info, nullptr);
    return out;
}

std::vector<std::uint8_t> encodeRawFloat(std::span<const float> rgba, int level) {
    static_assert(sizeof(float) == 4);
    const std::size_t bytes = rgba.size() * sizeof(float);
    std::vector<std::uint8_t> out(ZSTD_compressBound(bytes));
    const std::size_t n = ZSTD_compress(out.data(), out.size(), rgba.data(), bytes, level);
    if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
    out.resize(n);
    return out;
}

std::vector<float> decodeRawFloat(std::span<const std::uint8_t> data, std::size_t floats) {
    const unsigned long long size = ZSTD_getFrameContentSize(data.data(), data.size());
    if (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN ||
        size != floats * sizeof(float))
        throw std::runtime_error("not a zstd float frame of the expected size");
    std::vector<float> out(floats);
    const std::size_t n = ZSTD_decompress(out.data(), floats * sizeof(float), data.data(), data.size());
    if (ZSTD_isError(n) || n != floats * sizeof(float))
        throw std::runtime_error("zstd float frame: cannot decompress");
    return out;
}

}  // namespace vx::net
