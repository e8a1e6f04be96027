#pragma once
/// @file device_textures.h
/// Texture-unit copies for the hardware sampler's fast path (STYLE.md G8): the precomputed
/// gradient volume, and the 1D and pre-integrated TF tables as filtered textures. Host API; each
/// owns its CUDA array and texture object and frees them on destruction.

#include <array>
#include <cstdint>

#include <cuda_runtime.h>

#include "vx/core/math.h"
#include "vx/volume/volume.h"

namespace vx {

/// Per voxel the central differences ½·(v[i+1] − v[i−1]) along x, y, z, the neighbours clamped to
/// the volume (v[−1] = v[0], v[n] = v[n−1]), stored as half floats (8 bytes per voxel) in a 3D
/// array read through a linear-filtered texture. Trilinear interpolation commutes with the
/// one-voxel shift of the taps, so the filtered value at p is the 6-tap central difference of the
/// trilinear field at p, clamping at the faces included, up to half-float and 8-bit filter rounding.
class GradientVolume {
public:
    GradientVolume() = default;
    ~GradientVolume();
    GradientVolume(const GradientVolume&) = delete;
    GradientVolume& operator=(const GradientVolume&) = delete;

    /// Builds from the linear device copy `voxels` of a volume of `type` and `dims`; values are
    /// stored divided by scale() so that any difference fits a half float.
    void build(const void* voxels, ScalarType type, std::array<int, 3> dims, std::array<double, 2> valueRange);
    bool built() const { return mTex != 0; }
    cudaTextureObject_t texture() const { return mTex; }
    float scale() const { return mScale; }
    std::uint64_t bytes() const { return mBytes; }

private:
    cudaArray_t mArray = nullptr;
    cudaTextureObject_t mTex = 0;
    float mScale = 1.0f;
    std::uint64_t mBytes = 0;
};

/// A float4 table (n entries, or n × n) in a CUDA array with a linear-filtered texture,
/// refreshed from a device table of the same shape whenever the table changes; stored as float4,
/// or as half floats (each entry rounded to 11 significant bits, 8 bytes: the texture unit fetches
/// a half-float 2D table 2.5–3.9× faster on the H100, BENCHMARKS.md, fifteenth session). Reads
/// return float4 either way.
class TableTexture {
public:
    TableTexture() = default;
    ~TableTexture();
    TableTexture(const TableTexture&) = delete;
    TableTexture& operator=(const TableTexture&) = delete;

    /// Copies `n` (rows == 1) or n × n (rows == n) float4 entries from device memory `table`,
    /// as half floats where `half`.
    void update(const Vec4f* table, int n, int rows, bool half = false);
    cudaTextureObject_t texture() const { return mTex; }
    bool half() const { return mHalf; }
    /// 16 bytes an entry either way: float4 in the array, or half floats in the array and staged.
    std::uint64_t bytes() const { return std::uint64_t(mN) * std::uint64_t(mRows) * 16u; }

private:
    void release();
    cudaArray_t mArray = nullptr;
    cudaTextureObject_t mTex = 0;
    void* mStaging = nullptr;  ///< with half floats, the converted entries on their way into the array
    int mN = 0, mRows = 0;
    bool mHalf = false;
};

}  // namespace vx
