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

/// Piece `segment` of `segments` of the integration pass (composite only) for pixel (px, py) over
/// the interval the passes left: the pass's samples j0 … jEnd − 1 cut into `segments` runs of
/// (nearly) equal length, so that as many threads integrate one long ray side by side (a lone
/// frame's time is that of its longest rays). `c` is the piece's own pre-multiplied RGBA, front
/// to back; composeSegments() joins the pieces. One piece is the whole pass, sample for sample.
/// Each piece stops at its own early ray termination, so a ray cut in pieces takes the samples
/// behind its opaque front that one thread would have left out: the image differs from the uncut
/// one by at most 1 − ert per channel (plus rounding), and not at all with termination off.
template <class Sampler, class Tf, class Shade, class Real>
VX_HOSTDEV inline PixelStats integrateSegment(int px, int py, const FrameParams& fp,
                                              const Sampler& sample, const RayInterval<Real>& iv,
                                              int segment, int segments, Vec4<Real>& c) {
    PixelStats stats;
    c = Vec4<Real>{};
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    if (s.count <= 0 || iv.state != RayInterval<Real>::kOpen) {
        if (s.count > 0 && segment == 0) stats.skipped = std::uint32_t(s.count);
        return stats;
    }
    Real tf = iv.t1;
    // As in marchRay: a tightened end gets the rounding tolerance of the clipped far end.
    if (tf < s.t.t1) tf = vxMin(tf + s.endTolerance, s.t.t1);
    // The samples at or after λ_near and at or before λ_far (at() is non-decreasing in j).
    const int j0 = vxMin(s.grid.firstAtOrAfter(iv.t0), s.count);
    const int jEnd = vxMax(j0, vxMin(s.grid.firstAfter(tf), s.count));
    const int n = jEnd - j0;
    const int begin = j0 + int(std::int64_t(n) * segment / segments);
    const int end = j0 + int(std::int64_t(n) * (segment + 1) / segments);
    CompositeMarcher<Sampler, Tf, Shade, Real> m{&fp, &sample, s.ray, s.shade, s.grid, s.exponent};
    int j = begin;
    // A piece after the first starts with pre-integration's previous sample fetched anew
    // (CompositeMarcher::process), the one the uncut ray carries over.
    const bool finished = m.template processRun<false>(j, end, Real(0));
    if (segment == 0) stats.skipped += std::uint32_t(j0);
    if (segment == segments - 1 && !finished) stats.skipped += std::uint32_t(s.count - jEnd);
    stats.taken = m.taken;
    stats.visible = m.visible;
    c = m.acc.c;
    return stats;
}

/// Front-to-back composition of a ray's pieces: `back` seen through `front`.
template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Vec4<Real> composeOver(const Vec4<Real>& front, const Vec4<Real>& back) {
    const Real t = Real(1) - front.w;
    return Vec4<Real>{front.x + t * back.x, front.y + t * back.y, front.z + t * back.z, front.w + t * back.w};
}

/// The integration pass (composite only) for pixel (px, py) over the interval the passes left.
template <class Sampler, class Tf, class Shade, class Real>
VX_HOSTDEV inline PixelStats integratePass(int px, int py, const FrameParams& fp,
                                           const Sampler& sample, const RayInterval<Real>& iv,
                                           float* rgba) {
    Vec4<Real> c;
    const PixelStats stats = integrateSegment<Sampler, Tf, Shade, Real>(px, py, fp, sample, iv, 0, 1, c);
    storePixel(c, rgba);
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
