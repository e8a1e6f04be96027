#pragma once
/// @file tf_lut.h
/// Trivially copyable views of transfer-function tables that kernels read by value (STYLE.md G3).
/// Colours are RGBA, pre-multiplied (r, g, b ≤ a), stored as Vec4f {x = r, y = g, z = b, w = a}.
/// Opacity is per `unitDistance` mm; the kernels correct it for their step length.

#include <cstdint>
#include <type_traits>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"

/// Forces inlining of the small functions of the per-sample path (GCC's inliner otherwise gives up
/// on them inside the larger kernels, and each sample pays calls and Vec4 returns through memory).
#ifndef VX_ALWAYS_INLINE
#if defined(__CUDACC__)
// nvcc: its own inliner handles device code (and __forceinline__ would repeat `inline`).
#define VX_ALWAYS_INLINE
#elif defined(__GNUC__)
#define VX_ALWAYS_INLINE __attribute__((always_inline))
#else
#define VX_ALWAYS_INLINE
#endif
#endif

namespace vx {

template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Vec4<Real> lerp4(const Vec4f& a, const Vec4f& b, Real f) {
    return Vec4<Real>(
        Real(a.x) + (Real(b.x) - Real(a.x)) * f, Real(a.y) + (Real(b.y) - Real(a.y)) * f,
        Real(a.z) + (Real(b.z) - Real(a.z)) * f, Real(a.w) + (Real(b.w) - Real(a.w)) * f);
}

/// A 1D table T(v) with `n` ≥ 2 entries spanning [lo, hi]: entry k sits at lo + k·(hi − lo)/(n −
/// 1). Lookups interpolate linearly and clamp outside [lo, hi] (the TF is constant there).
struct TfLut1DView {
    const Vec4f* rgba = nullptr;
    int n = 0;
    double lo = 0.0;
    double scale = 0.0;         ///< (n − 1) / (hi − lo): value → fractional entry
    float unitDistance = 1.0f;  ///< mm over which the stored opacity applies
    /// A CUDA texture object over the same entries (linear filter, unnormalised coordinates), or 0.
    /// Device code then lets the texture unit interpolate (8-bit fractional weights: the hardware
    /// sampler's fast path); host code, and device code with 0, interpolate in software.
    std::uint64_t texture = 0;

    /// Fractional entry coordinate of value v, clamped to [0, n − 1].
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE Real coord(Real v) const {
        const Real u = (v - Real(lo)) * Real(scale);
        return vxClamp(u, Real(0), Real(n - 1));
    }

    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE Vec4<Real> lookup(Real v) const {
        const Real u = coord(v);
#if defined(__CUDA_ARCH__)
        if (texture != 0) {
            const float4 t = tex1D<float4>(texture, float(u) + 0.5f);
            return Vec4<Real>(Real(t.x), Real(t.y), Real(t.z), Real(t.w));
        }
#endif
        int i = int(u);
        if (i > n - 2) i = n - 2;
        return lerp4(rgba[i], rgba[i + 1], u - Real(i));
    }
};

/// The pre-integrated table (TR §3, Engel et al. 2001), n × n entries over [lo, hi] on both axes,
/// row = a (the previous sample), column = b (the current one).
/// @warning Entries are in extinction form: {x, y, z} = mean of σ·ĉ and w = mean of σ over [a, b],
/// σ = −ln(1 − α) per unitDistance and ĉ = rgb/α the un-premultiplied colour; not the mean RGBA.
/// The mean α would underestimate a segment's opacity wherever α varies within it.
/// Lookups interpolate bilinearly and clamp; the host builds [lo, hi] to cover the volume's range
/// so that clamping never cuts a segment short.
struct TfLut2DView {
    const Vec4f* rgba = nullptr;
    int n = 0;
    double lo = 0.0;
    double scale = 0.0;  ///< (n − 1) / (hi − lo)
    float unitDistance = 1.0f;
    /// As TfLut1DView::texture: a 2D texture object over the entries (x = b, y = a), or 0.
    std::uint64_t texture = 0;

    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE Vec4<Real> lookup(Real a, Real b) const {
        const Real ua = vxClamp((a - Real(lo)) * Real(scale), Real(0), Real(n - 1));
        const Real ub = vxClamp((b - Real(lo)) * Real(scale), Real(0), Real(n - 1));
#if defined(__CUDA_ARCH__)
        if (texture != 0) {
            const float4 t = tex2D<float4>(texture, float(ub) + 0.5f, float(ua) + 0.5f);
            return Vec4<Real>(Real(t.x), Real(t.y), Real(t.z), Real(t.w));
        }
#endif
        int i = int(ua);
        int j = int(ub);
        if (i > n - 2) i = n - 2;
        if (j > n - 2) j = n - 2;
        const Real fa = ua - Real(i);
        const Real fb = ub - Real(j);
        const Vec4f* row0 = rgba + static_cast<long long>(i) * n;
        const Vec4f* row1 = row0 + n;
        const Vec4<Real> c0 = lerp4(row0[j], row0[j + 1], fb);
        const Vec4<Real> c1 = lerp4(row1[j], row1[j + 1], fb);
        return Vec4<Real>(c0.x + (c1.x - c0.x) * fa, c0.y + (c1.y - c0.y) * fa,
                          c0.z + (c1.z - c0.z) * fa, c0.w + (c1.w - c0.w) * fa);
    }
};

static_assert(std::is_trivially_copyable_v<TfLut1DView>);
static_assert(std::is_trivially_copyable_v<TfLut2DView>);

}  // namespace vx
