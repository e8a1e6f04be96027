#pragma once
/// @file image_codec.h
/// In-memory image codecs of the wire protocol (DESIGN.md §3 "Images"): JPEG through libjpeg-turbo
/// for interactive frames, PNG (libpng) for lossless stills, zstd-compressed float32 RGBA for
/// regression. Shared by the server's encoder pool and the client library. Host only.

#include <cstdint>
#include <span>
#include <vector>

#include "vx/codec/png.h"

namespace vx {
class ThreadPool;
}

namespace vx::net {

/// A pre-multiplied float RGBA frame (W·H·4) to RGBA8, each channel rounded to nearest after
/// clamping to [0, 1] (NaN → 0), exactly as overBlackRgb8 rounds, so RGB equals the CLI's PNG.
std::vector<std::uint8_t> quantizeRgba8(std::span<const float> rgba);

/// RGB of an RGBA8 pre-multiplied image (the image over black).
Image8 rgbOverBlack(const std::vector<std::uint8_t>& rgba8, int width, int height);

/// JPEG of the image over black; quality 1 … 100 (4:4:4 chroma at ≥ 90, else 4:2:0). Throws
/// std::runtime_error on failure.
std::vector<std::uint8_t> encodeJpeg(const std::vector<std::uint8_t>& rgba8, int width, int height,
                                     int quality);
/// Decodes a JPEG into RGBA8 (α = 255). Throws std::runtime_error on a bad stream or when its
/// size is not width × height.
std::vector<std::uint8_t> decodeJpeg(std::span<const std::uint8_t> data, int width, int height);

/// A JPEG frame in horizontal strips, each a JPEG of its own (top first), so that both ends can
/// encode and decode the strips in parallel (Render.jpeg_strips in voxcast.proto).
struct JpegStrips {
    std::vector<std::uint8_t> bytes;       ///< the strips' JPEGs, one after the other
    std::vector<std::uint32_t> stripBytes;  ///< each strip's length in `bytes`
    std::vector<std::uint32_t> stripRows;   ///< each strip's rows; they sum to the height
};

/// The most strips a frame is split into, and the fewest rows a strip has.
inline constexpr int kMaxJpegStrips = 16;
inline constexpr int kMinJpegStripRows = 64;

/// Rows of each strip when `height` rows are split into at most `strips` (≤ kMaxJpegStrips): equal
/// heights in whole MCU rows (16 rows at 4:2:0, 8 at 4:4:4, by `quality` as encodeJpeg chooses),
/// each at least kMinJpegStripRows, the last taking the rest.
std::vector<std::uint32_t> jpegStripRows(int height, int strips, int quality);

/// encodeJpeg of each strip of jpegStripRows(height, strips, quality), the strips run on `pool`
/// (one after the other when it is null). Throws std::runtime_error on failure.
JpegStrips encodeJpegStrips(const std::vector<std::uint8_t>& rgba8, int width, int height,
                            int quality, int strips, ThreadPool* pool);
/// Decodes strips into one RGBA8 frame (α = 255), the strips run on `pool` (or one after the
/// other). Throws std::runtime_error where the lengths do not add up to the data, the rows to the
/// height, or a strip is not a JPEG of width × its rows: the layout comes from the other end of
/// the wire.
std::vector<std::uint8_t> decodeJpegStrips(std::span<const std::uint8_t> data,
                                           std::span<const std::uint32_t> stripBytes,
                                           std::span<const std::uint32_t> stripRows, int width,
                                           int height, ThreadPool* pool);

/// PNG (RGBA8, colour type 6) of the pre-multiplied pixels. Fast compression (level 1).
std::vector<std::uint8_t> encodePngRgba(const std::vector<std::uint8_t>& rgba8, int width,
                                        int height);
/// Decodes an RGBA8 PNG of exactly width × height. Throws std::runtime_error otherwise.
std::vector<std::uint8_t> decodePngRgba(std::span<const std::uint8_t> data, int width, int height);

/// zstd of the float32 frame's little-endian bytes; level 1 … 19.
std::vector<std::uint8_t> encodeRawFloat(std::span<const float> rgba, int level);
/// Decodes a zstd float32 frame of exactly `floats` values. Throws std::runtime_error otherwise.
std::vector<float> decodeRawFloat(std::span<const std::uint8_t> data, std::size_t floats);

}  // namespace vx::net
