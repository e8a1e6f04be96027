#pragma once
/// @file march.h
/// THE hot loop, shared by every backend (DESIGN.md §4, STYLE.md G2): ray setup → clipRay →
/// empty-space skipping → sampling → integration → one pixel. Templated over the sampler, the TF
/// kind, the integration mode, the shading model and the arithmetic (float or double).
///
/// @warning Sample j sits at λ_j = λ_near + (j + jitter)·Δ for every j with λ_j ≤ λ_far (inclusive,
/// up to a rounding tolerance), λ_near and λ_far being the clipped interval. Skipping only decides
/// which j are evaluated; λ_j is always computed from j by this one formula, so images with
/// skipping on and off see bit-identical samples.

#include <cstdint>
#include <type_traits>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/geometry/clip.h"
#include "vx/kernels/frame_params.h"
#include "vx/kernels/integrators.h"
#include "vx/kernels/shading.h"
#include "vx/kernels/skip.h"

namespace vx {

/// Per-pixel counters for RenderStats.
struct PixelStats {
    std::uint32_t taken = 0;    ///< volume samples evaluated (gradient taps not counted)
    std::uint32_t skipped = 0;  ///< samples of the clipped interval that skipping left out
    /// Composite samples whose source α was > 0 (host only: the device takes the same samples, so
    /// the CPU's count is the ideal of both — what a skipper that fetched nothing else would take).
    std::uint32_t visible = 0;
};

/// Counts a composite sample of source α > 0 (host builds only; see PixelStats::visible).
VX_HOSTDEV VX_ALWAYS_INLINE inline void countVisible([[maybe_unused]] std::uint32_t& visible) {
#if !defined(__CUDA_ARCH__)
    ++visible;
#endif
}

/// The sample positions of one ray.
template <class Real>
struct SampleGrid {
    Real t0;      ///< λ_near
    Real jitter;  ///< in [0, 1)
    Real step;    ///< Δ
    VX_HOSTDEV Real at(int j) const { return t0 + (Real(j) + jitter) * step; }
    /// The smallest j ≥ 0 with at(j) ≥ t, consistent with at()'s own rounding.
    VX_HOSTDEV int firstAtOrAfter(Real t) const {
        int j = guess(t);
        while (j > 0 && at(j - 1) >= t) --j;
        while (at(j) < t) ++j;
        return j;
    }
    /// The smallest j ≥ 0 with at(j) > t.
    VX_HOSTDEV int firstAfter(Real t) const {
        int j = guess(t);
        while (j > 0 && at(j - 1) > t) --j;
        while (at(j) <= t) ++j;
        return j;
    }

private:
    VX_HOSTDEV int guess(Real t) const {
        const Real g = vxCeil((t - t0) / step - jitter);
        return g > Real(0) ? int(vxMin(g, Real(1 << 30))) : 0;
    }
};

/// Rounding tolerance for the inclusive far end, index units: ~10 float ulps at λ ≈ 1000, so a
/// sample meant to sit on the far face is not lost to rounding (both precisions use the same one).
template <class Real>
VX_HOSTDEV inline Real inclusiveEnd(Real t1) {
    return t1 + Real(1e-4) + Real(1e-6) * vxAbs(t1);
}

/// Evaluates composite samples one at a time, remembering the previous value for pre-integration.
template <class Sampler, class Tf, class Shade, class Real>
struct CompositeMarcher {
    const FrameParams* fp;
    const Sampler* sample;
    Ray<Real> ray;
    ShadeContext<Real> shade;
    SampleGrid<Real> grid;
    Real exponent;  ///< step length / unitDistance, for the opacity correction
    Composite::State<Real> acc{};
    int prevJ = -2;
    Real prevV = Real(0);
    std::uint32_t taken = 0;
    std::uint32_t visible = 0;  ///< PixelStats::visible

    /// Integrates sample j; true when early ray termination ends the ray.
    VX_HOSTDEV VX_ALWAYS_INLINE bool process(int j) {
        const Vec3<Real> p = ray.origin + ray.dir * grid.at(j);
        const Real v = (*sample)(p);
        ++taken;
        Real prev = v;  // the first segment of a ray degenerates to T(v) = T2D(v, v)
        if constexpr (Tf::kPreintegrated) {
            if (j > 0) {
                if (prevJ == j - 1) {
                    prev = prevV;
                } else {  // resuming after a skipped run: fetch the same sample skip-off saw
                    prev = (*sample)(ray.origin + ray.dir * grid.at(j - 1));
                    ++taken;
                }
            }
            prevJ = j;
            prevV = v;
        }
        const Vec4<Real> src = source(j, prev, v, p);
        if (!(src.w > Real(0))) return false;
        countVisible(visible);
        Composite::blend(acc, src);
        return Composite::done(acc, fp->ertThreshold);
    }

    /// Whether runs of samples go in batches (processBatch): their fetches and table look-ups are
    /// independent, so one ray keeps several in flight. The CPU does (FrameParams::sampleBatching's
    /// default: one sample's chain of dependent latencies — fetch → table → log/exp → divide —
    /// leaves the core idle otherwise); on the GPU it is the renderer's choice: more registers per
    /// thread against more latency hidden per ray, which pays where a launch has too few rays to
    /// hide it (one 512² frame).
    VX_HOSTDEV VX_ALWAYS_INLINE bool batched() const { return fp->sampleBatching == SampleBatching::Batched; }

    /// Where sample j (at `p`) is shaded: at p; with pre-integration, at the midpoint of its
    /// segment [λ_{j−1}, λ_j], whose colour the whole segment emits. Lit at its far end, a segment
    /// is shaded as if it lay Δ/2 deeper: a first-order error that made shaded pre-integration
    /// less accurate than plain sampling (Convergence.ShadedPreintegrationStaysSecondOrder). The
    /// first segment of a ray degenerates to its sample.
    VX_HOSTDEV VX_ALWAYS_INLINE Vec3<Real> shadingPoint(int j, const Vec3<Real>& p) const {
        if constexpr (Tf::kPreintegrated && Shade::kShaded) {
            if (j > 0) return ray.origin + ray.dir * (Real(0.5) * (grid.at(j - 1) + grid.at(j)));
        }
        return p;
    }

    /// Source colour of sample j (at `p`; previous value `prev` for pre-integration): zero where
    /// the table says transparent, else corrected and shaded. Blending a zero source changes nothing.
    /// Correcting before shading is the same product (shading scales the colour and adds a
    /// specular term ∝ α, both linear in the correction's factor α'/α).
    VX_HOSTDEV VX_ALWAYS_INLINE Vec4<Real> source(int j, Real prev, Real v, const Vec3<Real>& p) const {
        if constexpr (Shade::kShaded && !Tf::kSegmented) {
            // A sample that the TF's zero ranges do not cull is nearly always visible, so its
            // gradient is fetched beside its table entry rather than after it: one fetch latency
            // less on each visible sample's chain; a culled sample fetches neither.
            if (Tf::culls(*fp, prev, v)) return Vec4<Real>{};
            const Vec3<Real> gi = Shade::gradient(*sample, shadingPoint(j, p));
            const Vec4<Real> src = classifySample<Tf>(*fp, prev, v, p);
            if (!(src.w > Real(0))) return Vec4<Real>{};
            return Shade::apply(Tf::correct(src, exponent), gi, shade);
        } else {
            const Vec4<Real> src = classifySample<Tf>(*fp, prev, v, p);
            if (!(src.w > Real(0))) return Vec4<Real>{};
            return Shade::apply(Tf::correct(src, exponent), Shade::gradient(*sample, shadingPoint(j, p)), shade);
        }
    }

    /// Samples per batch (processBatch): more where each sample's chain is short (unshaded).
    static constexpr int kBatch = Shade::kShaded ? 2 : 4;

    /// Integrates samples j … j + kBatch − 1, all to be taken, as process() one by one would (the
    /// same operations, so the same bits): their fetches, classification, correction and shading
    /// are independent and evaluated side by side; the blends stay in order. True when early ray
    /// termination ends the ray; `used` is then the samples consumed (1 … kBatch).
    VX_HOSTDEV VX_ALWAYS_INLINE bool processBatch(int j, int& used) {
        constexpr int N = kBatch;
        Vec3<Real> p[N];
        Real v[N];
        for (int k = 0; k < N; ++k) p[k] = ray.origin + ray.dir * grid.at(j + k);
        for (int k = 0; k < N; ++k) v[k] = (*sample)(p[k]);
        Real prev0 = v[0];
        if constexpr (Tf::kPreintegrated) {
            if (j > 0) {
                if (prevJ == j - 1) {
                    prev0 = prevV;
                } else {  // resuming after a skipped run, as process()
                    prev0 = (*sample)(ray.origin + ray.dir * grid.at(j - 1));
                    ++taken;
                }
            }
            prevJ = j + N - 1;
            prevV = v[N - 1];
        }
        Vec4<Real> src[N];
        for (int k = 0; k < N; ++k) {
            const Real prev = !Tf::kPreintegrated ? v[k] : (k == 0 ? prev0 : v[k - 1]);
            src[k] = source(j + k, prev, v[k], p[k]);
        }
        // Unrolled on the device: src[k] indexed by a loop counter would put the batch in local memory.
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
        for (int k = 0; k < N; ++k) {
            ++taken;
            if (src[k].w > Real(0)) countVisible(visible);
            Composite::blend(acc, src[k]);
            // A transparent sample leaves acc as it was (not terminated): checking is harmless.
            if (Composite::done(acc, fp->ertThreshold)) {
                used = k + 1;
                return true;
            }
        }
        used = N;
        return false;
    }

    /// Integrates samples j, j + 1, … while j < end and (unless `bounded` is false)
    /// grid.at(j) ≤ last; true when early ray termination ends the ray. j ends one past the last
    /// sample used.
    template <bool bounded>
    VX_HOSTDEV VX_ALWAYS_INLINE bool processRun(int& j, int end, Real last) {
        if (batched()) {
            // at() is non-decreasing in j: at(j + kBatch − 1) ≤ last implies the others are.
            while (j + kBatch - 1 < end && (!bounded || grid.at(j + kBatch - 1) <= last)) {
                int used = 0;
                const bool stop = processBatch(j, used);
                j += used;
                if (stop) return true;
            }
        }
        while (j < end && (!bounded || grid.at(j) <= last)) {
            if (process(j++)) return true;
        }
        return false;
    }
};

/// Integrates samples j = 0 … count − 1 of `grid` along `r` (t: the clipped interval, its end
/// already widened by `endTolerance` = what inclusiveEnd() added); returns pre-multiplied RGBA.
/// @warning `count` is decided by the caller in double (renderPixel), so the float32 and float64
/// paths integrate the same samples; only their arithmetic differs.
template <class Sampler, class Tf, class Mode, class Shade, class Real>
VX_HOSTDEV inline Vec4<Real> marchRay(const Ray<Real>& r, Interval<Real> t,
                                      const SampleGrid<Real>& grid, int count,
                                      const FrameParams& fp, const Sampler& sample,
                                      const ShadeContext<Real>& shade, Real exponent,
                                      Real endTolerance, PixelStats& stats) {
    if (count <= 0) return Vec4<Real>{};
    const int levels = fp.numSkipLevels;

    if constexpr (Mode::kComposite) {
        CompositeMarcher<Sampler, Tf, Shade, Real> m{&fp, &sample, r, shade, grid, exponent};
        if (levels == 0) {
            int j = 0;
            m.template processRun<false>(j, count, Real(0));
            stats.taken += m.taken;
            stats.visible += m.visible;
            return m.acc.c;
        }
        // Coarse levels tighten [λ_near, λ_far]; the sample grid stays anchored at t.t0.
        // The optical depth the samples left out may still hold (skip.h): transparent bricks are
        // below θ, not empty, and skipped only while the ray can afford them.
        Real depthLeft = Real(kSkipOpticalDepthBudget);
        Real tn = t.t0, tf = t.t1;
        for (int l = 0; l + 1 < levels; ++l) {
            if (!tightenInterval(r, fp.skipLevels[l], tn, tf, grid.step, exponent, fp.ertThreshold,
                                 &depthLeft)) {
                stats.skipped += std::uint32_t(count);
                return Vec4<Real>{};
            }
        }
        const bool tightenedEnd = tf < t.t1;
        // The last visible brick's exit gets the same rounding tolerance as the clipped far end:
        // a sample a hair past it (the box's far face, when the brick is the last one) is one the
        // walk without skipping takes.
        if (tightenedEnd) tf = vxMin(tf + endTolerance, t.t1);
        // The finest level is walked brick by brick while integrating.
        const SkipLevelView& fine = fp.skipLevels[levels - 1];
        int j = vxMin(grid.firstAtOrAfter(tn), count);
        std::uint32_t skipped = std::uint32_t(j);
        BrickDda<Real> dda(r, fine, tn, tf);
        int brick = 0;
        Real enter = tn, exit = tn;
        bool finished = false;
        // A run of transparent bricks that cost no skip budget (their α bound is 0, skip.h) is
        // skipped in one go at its end: j = firstAfter(last exit) is what resolving each brick
        // would give, exits being non-decreasing and firstAfter monotone; one grid search per run
        // instead of one per brick (most skipped bricks are such: air, and soft tissue for Bones).
        bool pending = false;
        Real pendingExit = tn;
        auto resolvePending = [&]() {
            if (!pending) return;
            pending = false;
            const int after = vxMin(grid.firstAfter(pendingExit), count);
            if (after > j) {
                skipped += std::uint32_t(after - j);
                j = after;
            }
        };
        while (!finished && dda.next(fine, brick, enter, exit)) {
            const BrickState b = readBrick(fine, brick);
            bool take = !b.transparent;
            if (!take && skipsForFree(b)) {
                pending = true;
                pendingExit = exit;
                continue;
            }
            resolvePending();
            int after = j;
            if (!take) {
                after = vxMin(grid.firstAfter(exit), count);
                const Real d = skippedDepth(b, Real(vxMax(after - j, 0)), exponent);
                if (d <= depthLeft) {
                    depthLeft -= d;
                } else {
                    take = true;  // more depth than the ray may still leave out: take its samples
                }
            }
            if (take) {
                finished = m.template processRun<true>(j, count, exit);
                // A pre-integrated segment that starts in this brick ends one sample later.
                if constexpr (Tf::kPreintegrated) {
                    if (!finished && j < count && m.process(j++)) finished = true;
                }
            } else if (after > j) {
                skipped += std::uint32_t(after - j);
                j = after;
            }
        }
        if (!finished) resolvePending();
        // Rounding can end the walk a hair before its end; take what is left rather than lose it,
        // unless a coarse level found the rest transparent.
        while (!finished && j < count && (!tightenedEnd || grid.at(j) <= tf)) {
            finished = m.process(j++);
        }
        if (!finished && count > j) skipped += std::uint32_t(count - j);
        stats.taken += m.taken;
        stats.visible += m.visible;
        stats.skipped += skipped;
        return m.acc.c;
    } else {
        typename Mode::template State<Real> s{};
        int j = 0;
        if (!Mode::kSkippable || levels == 0) {
            for (; j < count; ++j) Mode::add(s, sample(r.origin + r.dir * grid.at(j)));
            stats.taken += std::uint32_t(j);
        } else {
            // Walk the finest level; a brick whose [min, max] cannot change the running result is
            // skipped exactly (MIP: max ≤ running max; MinIP: min ≥ running min).
            const SkipLevelView& fine = fp.skipLevels[levels - 1];
            BrickDda<Real> dda(r, fine, t.t0, t.t1);
            int brick = 0;
            Real enter = t.t0, exit = t.t0;
            std::uint32_t taken = 0, skipped = 0;
            while (dda.next(fine, brick, enter, exit)) {
                const Real bmin = Real(fine.minMax[2 * brick]);
                const Real bmax = Real(fine.minMax[2 * brick + 1]);
                if (Mode::mayChange(s, bmin, bmax)) {
                    for (; j < count && grid.at(j) <= exit; ++j, ++taken) {
                        Mode::add(s, sample(r.origin + r.dir * grid.at(j)));
                    }
                } else {
                    const int after = vxMin(grid.firstAfter(exit), count);
                    if (after > j) {
                        skipped += std::uint32_t(after - j);
                        j = after;
                    }
                }
            }
            // Rounding may leave the last sample just past the walk's last exit.
            for (; j < count; ++j, ++taken) {
                Mode::add(s, sample(r.origin + r.dir * grid.at(j)));
            }
            stats.taken += taken;
            stats.skipped += skipped;
        }
        if (s.n == 0) return Vec4<Real>{};
        // The integrated value goes through the TF once, α as it is, never shaded (DESIGN.md §3).
        return fp.tf1d.lookup(Mode::value(s));
    }
}

/// Everything a ray needs before its samples: the ray re-based at its clipped entry, the clipped
/// interval, the sample grid and count (decided in double for both precisions), and the per-ray
/// constants of opacity correction and shading. count == 0: the ray misses (or is clipped away).
template <class Real>
struct RaySetup {
    Ray<Real> ray;
    Interval<Real> t;       ///< [0, λ_far + tolerance] after re-basing
    SampleGrid<Real> grid;  ///< anchored at t.t0
    int count = 0;          ///< samples j = 0 … count − 1
    Real endTolerance = Real(0);  ///< what inclusiveEnd() added to λ_far
    Real exponent = Real(0);      ///< step length / unitDistance
    ShadeContext<Real> shade;
};

/// A ray's shading constants: its headlight direction and the frame's gradient-to-patient rows.
template <class Real>
VX_HOSTDEV inline ShadeContext<Real> shadeContextFor(const Vec3<Real>& toLight, const FrameParams& fp) {
    ShadeContext<Real> shade;
    shade.toLight = toLight;
    for (int row = 0; row < 3; ++row) {
        shade.gradRow[row] = Vec3<Real>(Real(fp.gradientToPatient.m[row][0]),
                                        Real(fp.gradientToPatient.m[row][1]),
                                        Real(fp.gradientToPatient.m[row][2]));
    }
    return shade;
}

/// Ray setup of pixel (px, py): generation through P⁻¹, clipping, the sample count.
template <class Real>
VX_HOSTDEV inline RaySetup<Real> setupRay(int px, int py, const FrameParams& fp) {
    RaySetup<Real> s{};
    // Ray setup, clipping and the sample count are decided in double for both paths, so float32
    // and float64 integrate the same samples (a boundary sample cannot flip with the precision).
    Ray<double> rayD;
    Interval<double> tD = generateRay(fp.invP, px, py, rayD);
    // A ray parallel to a face that P⁻¹'s rounding puts a hair outside it (the outer row or
    // column of an axis-aligned view) lies in the face: the boundary counts as inside (§3).
    const double last[3] = {double(fp.nx - 1), double(fp.ny - 1), double(fp.nz - 1)};
    for (int a = 0; a < 3; ++a) {
        if (!(vxAbs(rayD.dir[a]) < 1e-12)) continue;
        const double tol = 1e-9 * (1.0 + last[a]);
        const double o = rayD.origin[a];
        if (o < 0.0 && o > -tol) rayD.origin[a] = 0.0;
        if (o > last[a] && o < last[a] + tol) rayD.origin[a] = last[a];
    }
    tD = clipRay(rayD, fp.nx, fp.ny, fp.nz, fp.planes, fp.numPlanes, tD);
    float jitterF = 0.0f;
    if (fp.jitter != nullptr && fp.jitterSize > 0) {
        jitterF = fp.jitter[(py % fp.jitterSize) * fp.jitterSize + px % fp.jitterSize];
    }
    if (tD.empty()) return s;
    const double far = inclusiveEnd(tD.t1);
    const double endTolerance = far - tD.t1;
    // Re-base the ray at its entry point (in double): λ then runs from 0 whatever the near
    // plane's distance, so float32 keeps its resolution along the ray (a near plane 1e6
    // voxels away leaves float λ a 1/16-voxel grid otherwise). Sample j still sits at
    // λ_near + (j + jitter)·Δ of the original ray; the far end keeps the tolerance that
    // inclusiveEnd() gives the original λ_far.
    rayD.origin = rayD.origin + rayD.dir * tD.t0;
    tD = Interval<double>{0.0, far - tD.t0};
    s.count = SampleGrid<double>{tD.t0, double(jitterF), double(fp.step)}.firstAfter(tD.t1);
    if (s.count <= 0) {
        s.count = 0;
        return s;
    }
    s.ray = Ray<Real>{Vec3<Real>(rayD.origin), Vec3<Real>(rayD.dir)};
    s.t = Interval<Real>{Real(tD.t0), Real(tD.t1)};
    s.grid = SampleGrid<Real>{s.t.t0, Real(jitterF), Real(fp.step)};
    s.endTolerance = Real(endTolerance);
    // Per-ray constants: physical step length (opacity correction) and the headlight.
    const Ray<Real>& ray = s.ray;
    const Vec3<Real> dirMm{Real(fp.indexToPatient.m[0][0]) * ray.dir.x +
                               Real(fp.indexToPatient.m[0][1]) * ray.dir.y +
                               Real(fp.indexToPatient.m[0][2]) * ray.dir.z,
                           Real(fp.indexToPatient.m[1][0]) * ray.dir.x +
                               Real(fp.indexToPatient.m[1][1]) * ray.dir.y +
                               Real(fp.indexToPatient.m[1][2]) * ray.dir.z,
                           Real(fp.indexToPatient.m[2][0]) * ray.dir.x +
                               Real(fp.indexToPatient.m[2][1]) * ray.dir.y +
                               Real(fp.indexToPatient.m[2][2]) * ray.dir.z};
    const Real mmPerIndex = length(dirMm);
    s.exponent = Real(fp.step) * mmPerIndex / Real(fp.tf1d.unitDistance);
    s.shade = shadeContextFor(mmPerIndex > Real(0) ? -(dirMm / mmPerIndex) : Vec3<Real>{}, fp);
    return s;
}

/// What a ray's integration pass takes of its RaySetup (RunPiece): kept by the skip passes, which
/// set the ray up anyway, so that the set-up (in double) runs once a ray, not again in each of
/// its pieces. Nsight Compute on a lone 512² Native frame in 4 pieces: the set-up was 21 % of the
/// integration kernel's instructions. Its values are RaySetup's own, so the samples and bits are.
template <class Real>
struct alignas(16) RayStart {
    Ray<Real> ray;
    Vec3<Real> toLight;
    Real jitter = Real(0);
    Real exponent = Real(0);
    int count = 0;  ///< RaySetup::count: 0, the ray misses
};

template <class Real>
VX_HOSTDEV inline RayStart<Real> rayStartOf(const RaySetup<Real>& s) {
    RayStart<Real> r;
    r.ray = s.ray;
    r.toLight = s.shade.toLight;
    r.jitter = s.grid.jitter;
    r.exponent = s.exponent;
    r.count = s.count;
    return r;
}

/// Writes a pixel's pre-multiplied RGBA.
template <class Real>
VX_HOSTDEV inline void storePixel(const Vec4<Real>& c, float* rgba) {
    rgba[0] = float(c.x);
    rgba[1] = float(c.y);
    rgba[2] = float(c.z);
    rgba[3] = float(c.w);
}

/// Renders pixel i (x = i mod W, y = i div W, row 0 at the top) into rgba[0..3], pre-multiplied.
template <class Sampler, class Tf, class Mode, class Shade, class Real>
VX_HOSTDEV inline PixelStats renderPixel(int i, const FrameParams& fp, const Sampler& sample,
                                         float* rgba) {
    PixelStats stats;
    const RaySetup<Real> s = setupRay<Real>(i % fp.width, i / fp.width, fp);
    Vec4<Real> c{};
    if (s.count > 0) {
        c = marchRay<Sampler, Tf, Mode, Shade, Real>(s.ray, s.t, s.grid, s.count, fp, sample,
                                                     s.shade, s.exponent, s.endTolerance, stats);
    }
    storePixel(c, rgba);
    return stats;
}

}  // namespace vx
