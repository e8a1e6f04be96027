#pragma once
/// @file shading.h
/// Shading models as functors (STYLE.md G4): none, or Blinn–Phong with a headlight and VTK's
/// default coefficients, the gradient by 6-point central differences converted to patient space.

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/tf/tf_lut.h"  // VX_ALWAYS_INLINE

namespace vx {

/// What shading needs from the ray: the light direction (toward the camera, patient space, unit)
/// and the index → patient gradient transform (M⁻¹)ᵀ, upper 3 × 3.
template <class Real>
struct ShadeContext {
    Vec3<Real> toLight;
    Vec3<Real> gradRow[3];
};

/// A shading model has gradient() (the index-space gradient at a point: the sampler's fetches)
/// and apply() (a colour lit with that gradient); the marcher calls them apart so that a sample's
/// gradient fetches can be in flight beside its table read (CompositeMarcher::process).
struct NoShading {
    static constexpr bool kShaded = false;
    template <class Sampler, class Real>
    VX_HOSTDEV static Vec3<Real> gradient(const Sampler&, const Vec3<Real>&) {
        return Vec3<Real>{};
    }
    template <class Real>
    VX_HOSTDEV static Vec4<Real> apply(const Vec4<Real>& c, const Vec3<Real>&, const ShadeContext<Real>&) {
        return c;
    }
};

/// Blinn–Phong, headlight at the camera (so the half vector is the light vector), two-sided as
/// VTK's renderer is by default. Colours stay pre-multiplied: the white specular term is scaled by
/// α.
struct BlinnPhongHeadlight {
    static constexpr bool kShaded = true;
    static constexpr double kAmbient = 0.1;  // vtkVolumeProperty defaults
    static constexpr double kDiffuse = 0.7;
    static constexpr double kSpecular = 0.2;
    static constexpr double kSpecularPower = 10.0;
    /// Below this gradient magnitude (value units per mm) the normal is noise: leave unshaded.
    static constexpr double kMinGradient = 1e-6;
    /// Shading fades in linearly over |∇| ∈ [0, kFadeGradient] (value units per mm), so the image
    /// depends continuously on where a sample sits where the gradient vanishes (a hard switch at
    /// kMinGradient made 1e-9-voxel camera changes, and float32 vs float64, differ by ~0.2). CT
    /// tissue boundaries have tens to hundreds of HU/mm; noise in soft tissue ~10.
    static constexpr double kFadeGradient = 4.0;

    /// The index-space gradient at p: 6-point central differences, δ = 1 voxel (TR §3); a
    /// sampler that can share the taps' work (TrilinearSampler::centralDifference, the gradient
    /// volume's one fetch) does, any other takes six samples.
    template <class Sampler, class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec3<Real> gradient(const Sampler& sample, const Vec3<Real>& p) {
        if constexpr (requires { sample.centralDifference(p); }) {
            return sample.centralDifference(p);
        } else {
            const Real h = Real(0.5);
            return Vec3<Real>{
                (sample(Vec3<Real>(p.x + 1, p.y, p.z)) - sample(Vec3<Real>(p.x - 1, p.y, p.z))) *
                    h,
                (sample(Vec3<Real>(p.x, p.y + 1, p.z)) - sample(Vec3<Real>(p.x, p.y - 1, p.z))) *
                    h,
                (sample(Vec3<Real>(p.x, p.y, p.z + 1)) - sample(Vec3<Real>(p.x, p.y, p.z - 1))) *
                    h};
        }
    }

    /// `c` lit with the index-space gradient `gi` (gradient()).
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> apply(const Vec4<Real>& c, const Vec3<Real>& gi,
                                                        const ShadeContext<Real>& ctx) {
        const Vec3<Real> g{dot(ctx.gradRow[0], gi), dot(ctx.gradRow[1], gi),
                           dot(ctx.gradRow[2], gi)};
        const Real len = length(g);
        if (!(len > Real(kMinGradient))) return c;
        const Real nDotL = vxAbs(dot(g, ctx.toLight)) / len;
        const Real diffuse = Real(kAmbient) + Real(kDiffuse) * nDotL;
        // nDotL^10 by squaring: exact enough and cheaper than pow.
        const Real n2 = nDotL * nDotL;
        const Real n4 = n2 * n2;
        const Real n8 = n4 * n4;
        const Real spec = Real(kSpecular) * n8 * n2 * c.w;
        // shaded = c·diffuse + spec, blended with c by w = min(1, |∇| / kFadeGradient).
        const Real w = vxMin(Real(1), len / Real(kFadeGradient));
        const Real d = Real(1) + w * (diffuse - Real(1));
        const Real sp = w * spec;
        return Vec4<Real>(c.x * d + sp, c.y * d + sp, c.z * d + sp, c.w);
    }
};
static_assert(BlinnPhongHeadlight::kSpecularPower == 10.0,
              "apply() computes the power by squaring");

}  // namespace vx
