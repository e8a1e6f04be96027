#pragma once
/// @file tex_sampler.cuh
/// The hardware trilinear sampler (STYLE.md G8): the texture unit filters with 8-bit fractional
/// weights, and integer textures are read as normalised floats, so values come back on a slightly
/// coarser grid than the software sampler's. Device only. Same call shape as TrilinearSampler.

#include <cuda_runtime.h>

#include "vx/core/math.h"

namespace vx {

struct TexSampler {
    using RealType = float;
    cudaTextureObject_t tex = 0;
    float scale = 1.0f;  ///< normalised read → stored value (32767 for int16, 65535 for uint16, …)

    /// Voxel centres sit at integer index coordinates; texel centres at +0.5. Clamp addressing
    /// matches the software sampler's clamp to the box.
    __device__ float operator()(const Vec3<float>& p) const {
        return tex3D<float>(tex, p.x + 0.5f, p.y + 0.5f, p.z + 0.5f) * scale;
    }
};

/// The hardware sampler with the precomputed gradient volume (device_textures.h): shading takes
/// one filtered fetch instead of six taps (shading.h uses centralDifference when a sampler has it).
struct TexGradientSampler : TexSampler {
    cudaTextureObject_t gradient = 0;  ///< half4 central differences, linear filter
    float gradientScale = 1.0f;        ///< stored value → value units per voxel

    __device__ Vec3<float> centralDifference(const Vec3<float>& p) const {
        const float4 g = tex3D<float4>(gradient, p.x + 0.5f, p.y + 0.5f, p.z + 0.5f);
        return Vec3<float>{g.x * gradientScale, g.y * gradientScale, g.z * gradientScale};
    }
};

}  // namespace vx
