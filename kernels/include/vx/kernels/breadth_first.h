#pragma once
/// @file breadth_first.h
/// The TR's breadth-first empty-space skipping (TR §4.2), shared host/device: one pass per pyramid
/// level over every ray, each tightening the ray's [λ_near, λ_far] with tightenInterval() (and
/// charging its skip budget), then one integration pass that samples the tightened interval
/// without further skipping. A backend runs the passes as separate launches (the CUDA backend) or
/// back to back per pixel (tests). The samples are those of the fused walk's coarse levels: the
/// grid stays anchored at the clipped λ_near (march.h), so skipping never moves a sample.

#include <cstdint>

#include "vx/core/hostdev.h"
#include "vx/kernels/frame_params.h"
#include "vx/kernels/march.h"
#include "vx/kernels/skip.h"

namespace vx {

/// A ray's state between the passes, one per pixel per frame.
template <class Real>
struct RayInterval {
    enum State : int { kOpen = 0, kMissed = 1, kEmpty = 2 };
    Real t0 = Real(0), t1 = Real(0);  ///< the tightened interval, λ of the re-based ray (RaySetup)
    Real depthLeft = Real(0);         ///< the skip budget the ray has left (skip.h)
    int state = kMissed;              ///< kMissed: no samples; kEmpty: every brick transparent
};

/// Pass `level` (0 = the coarsest of fp.skipLevels) for pixel (px, py). Pass 0 initialises `iv`
/// from the clipped ray; later passes tighten what the previous one left.
template <class Real>
VX_HOSTDEV inline void tightenPass(int px, int py, const FrameParams& fp, int level,
                                   RayInterval<Real>& iv) {
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    if (level == 0) {
        iv.state = s.count > 0 ? RayInterval<Real>::kOpen : RayInterval<Real>::kMissed;
        iv.t0 = s.t.t0;
        iv.t1 = s.t.t1;
        iv.depthLeft = Real(kSkipOpticalDepthBudget);
    }
    if (iv.state != RayInterval<Real>::kOpen) return;
    if (!tightenInterval(s.ray, fp.skipLevels[level], iv.t0, iv.t1, s.grid.step, s.exponent,
                         fp.ertThreshold, &iv.depthLeft)) {
        iv.state = RayInterval<Real>::kEmpty;
    }
}

/// The integration pass (composite only) for pixel (px, py) over the interval the passes left.
template <class Sampler, class Tf, class Shade, class Real>
VX_HOSTDEV inline PixelStats integratePass(int px, int py, const FrameParams& fp,
                                           const Sampler& sample, const RayInterval<Real>& iv,
                                           float* rgba) {
    PixelStats stats;
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    if (s.count <= 0 || iv.state != RayInterval<Real>::kOpen) {
        if (s.count > 0) stats.skipped = std::uint32_t(s.count);
        storePixel(Vec4<Real>{}, rgba);
        return stats;
    }
    Real tf = iv.t1;
    // As in marchRay: a tightened end gets the rounding tolerance of the clipped far end.
    if (tf < s.t.t1) tf = vxMin(tf + s.endTolerance, s.t.t1);
    CompositeMarcher<Sampler, Tf, Shade, Real> m{&fp, &sample, s.ray, s.shade, s.grid, s.exponent};
    int j = vxMin(s.grid.firstAtOrAfter(iv.t0), s.count);
    std::uint32_t skipped = std::uint32_t(j);
    const bool finished = m.template processRun<true>(j, s.count, tf);
    if (!finished && s.count > j) skipped += std::uint32_t(s.count - j);
    stats.taken = m.taken;
    stats.skipped = skipped;
    storePixel(m.acc.c, rgba);
    return stats;
}

/// Every pass for one pixel in turn: the breadth-first result of a pixel, for tests and for a
/// backend without separate launches. Falls back to renderPixel where breadth-first does not
/// apply (no skip levels, or a scalar mode, whose skipping rules depend on the running value).
template <class Sampler, class Tf, class Mode, class Shade, class Real>
VX_HOSTDEV inline PixelStats renderPixelBreadthFirst(int i, const FrameParams& fp,
                                                     const Sampler& sample, float* rgba) {
    if constexpr (!Mode::kComposite) {
        return renderPixel<Sampler, Tf, Mode, Shade, Real>(i, fp, sample, rgba);
    } else {
        if (fp.numSkipLevels == 0) return renderPixel<Sampler, Tf, Mode, Shade, Real>(i, fp, sample, rgba);
        const int px = i % fp.width, py = i / fp.width;
        RayInterval<Real> iv;
        for (int l = 0; l < fp.numSkipLevels; ++l) tightenPass(px, py, fp, l, iv);
        return integratePass<Sampler, Tf, Shade, Real>(px, py, fp, sample, iv, rgba);
    }
}

}  // namespace vx
