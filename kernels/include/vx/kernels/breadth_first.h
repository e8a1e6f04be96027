#pragma once
/// @file breadth_first.h
/// The TR's breadth-first empty-space skipping (TR §4.2), shared host/device: one pass per pyramid
/// level over every ray, each tightening the ray's [λ_near, λ_far] with tightenInterval() (and
/// charging its skip budget), then one integration pass that samples the tightened interval
/// without further skipping; and the runs scheme, whose last pass keeps the gaps between visible
/// bricks (below). Both hand the integration pass SampleRuns. A backend runs the passes as
/// separate launches (the CUDA backend) or back to back per pixel (tests). Skipping never moves a
/// sample: the grid stays anchored at the clipped λ_near (march.h).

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

/// The most runs of samples a ray keeps (runsPass): with the count, 36 bytes a ray and frame.
inline constexpr int kMaxSampleRuns = 4;

/// The samples a ray's integration pass takes: runs [begin[k], end[k]) of sample indices, front to
/// back, with gaps between them; count 0: none. The TR's passes leave one run (their tightened
/// interval), the runs pass up to kMaxSampleRuns. On the device it lives in global memory (a run
/// index into a local array would put the ray's state in local memory).
struct SampleRuns {
    int count = 0;
    int begin[kMaxSampleRuns] = {};
    int end[kMaxSampleRuns] = {};
};

/// A ray's interval before any pass: the clipped ray, the whole skip budget.
template <class Real>
VX_HOSTDEV inline RayInterval<Real> clippedInterval(const RaySetup<Real>& s) {
    RayInterval<Real> iv;
    iv.state = s.count > 0 ? RayInterval<Real>::kOpen : RayInterval<Real>::kMissed;
    iv.t0 = s.t.t0;
    iv.t1 = s.t.t1;
    iv.depthLeft = Real(kSkipOpticalDepthBudget);
    return iv;
}

/// Pass `level` (0 = the coarsest of fp.skipLevels) for pixel (px, py). Pass 0 initialises `iv`
/// from the clipped ray; later passes tighten what the previous one left. `runs` (the last pass
/// of the TR's scheme): also writes the samples of the tightened interval, as one run.
template <class Real>
VX_HOSTDEV inline void tightenPass(const RaySetup<Real>& s, const FrameParams& fp, int level,
                                   RayInterval<Real>& iv, SampleRuns* runs = nullptr) {
    if (level == 0) iv = clippedInterval(s);
    if (iv.state == RayInterval<Real>::kOpen &&
        !tightenInterval(s.ray, fp.skipLevels[level], iv.t0, iv.t1, s.grid.step, s.exponent,
                         fp.ertThreshold, &iv.depthLeft)) {
        iv.state = RayInterval<Real>::kEmpty;
    }
    if (runs == nullptr) return;
    runs->count = 0;
    if (iv.state != RayInterval<Real>::kOpen) return;
    Real tf = iv.t1;
    // As in marchRay: a tightened end gets the rounding tolerance of the clipped far end.
    if (tf < s.t.t1) tf = vxMin(tf + s.endTolerance, s.t.t1);
    // The samples at or after λ_near and at or before λ_far (at() is non-decreasing in j).
    const int j0 = vxMin(s.grid.firstAtOrAfter(iv.t0), s.count);
    const int jEnd = vxMax(j0, vxMin(s.grid.firstAfter(tf), s.count));
    if (jEnd > j0) {
        runs->count = 1;
        runs->begin[0] = j0;
        runs->end[0] = jEnd;
    }
}

/// tightenPass for pixel (px, py), its ray set up here (one pass a launch); `start` (optional,
/// with the last pass) gets the ray's set-up for the integration pass (RunPiece::start).
template <class Real>
VX_HOSTDEV inline void tightenPass(int px, int py, const FrameParams& fp, int level,
                                   RayInterval<Real>& iv, SampleRuns* runs = nullptr,
                                   RayStart<Real>* start = nullptr) {
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    if (start != nullptr) *start = rayStartOf(s);
    tightenPass(s, fp, level, iv, runs);
}

// ---- Runs: breadth-first passes whose last one keeps the gaps ----------------------------------
//
// The TR's passes leave one interval per ray, from its first to its last non-transparent brick of
// the finest level, and the integration pass samples all of it, the transparent bricks between
// included (on the torso with Bones or Native, most of what it takes: rays graze a visible brick,
// cross air, then reach the body). The runs scheme (GpuSkipScheme::Runs) tightens on the coarse
// levels as the TR does, then walks the finest level exactly as the fused walk (marchRay) does —
// the same bricks taken, the same skip budget — without sampling, and records the samples it would
// take as up to kMaxSampleRuns runs; the integration pass samples just those. The samples, their
// order and so the image are the fused walk's, to the bit, for every ray with fewer runs than the
// limit; a ray with more has its last gaps filled (their samples taken, as skipping off takes
// them), which moves the image only where a skipped brick's α bound is not 0.

/// The runs pass for pixel (px, py): the finest level of fp.skipLevels walked over what the coarse
/// passes left in `coarse` (null with one level: the clipped interval), as marchRay's fused walk
/// walks it, writing the samples it takes to `runs`.
template <class Real>
VX_HOSTDEV inline void runsPass(const RaySetup<Real>& s, const FrameParams& fp, const RayInterval<Real>* coarse,
                                SampleRuns* runs) {
    const RayInterval<Real> iv = coarse != nullptr ? *coarse : clippedInterval(s);
    int n = 0;  // runs written; the current one is [b, e), open while e > b
    int b = 0, e = 0;
    // Appends samples [from, to) (from ≥ e): joins the current run when they follow it, else
    // starts a run, or, with every run taken, fills the gap (its samples are taken).
    auto add = [&](int from, int to) {
        if (to <= from) return;
        if (e > b && from > e && n + 1 < kMaxSampleRuns) {
            runs->begin[n] = b;
            runs->end[n] = e;
            ++n;
            b = from;
        } else if (!(e > b)) {
            b = from;
        }
        e = to;
    };
    if (s.count > 0 && iv.state == RayInterval<Real>::kOpen) {
        const SampleGrid<Real>& grid = s.grid;
        const int count = s.count;
        Real tn = iv.t0, tf = iv.t1;
        // As marchRay: a tightened end gets the rounding tolerance of the clipped far end.
        const bool tightenedEnd = tf < s.t.t1;
        if (tightenedEnd) tf = vxMin(tf + s.endTolerance, s.t.t1);
        Real depthLeft = iv.depthLeft;
        const SkipLevelView& fine = fp.skipLevels[fp.numSkipLevels - 1];
        int j = vxMin(grid.firstAtOrAfter(tn), count);
        BrickDda<Real> dda(s.ray, fine, tn, tf);
        int brick = 0;
        Real enter = tn, exit = tn;
        bool pending = false, ended = false;
        Real pendingExit = tn;
        while (dda.next(fine, brick, enter, exit)) {
            const BrickState br = readBrick(fine, brick);
            bool take = !br.transparent;
            if (!take && skipsForFree(br)) {
                pending = true;
                pendingExit = exit;
                continue;
            }
            if (pending) {  // a run of free bricks, skipped at its end as marchRay does
                pending = false;
                j = vxMax(j, vxMin(grid.firstAfter(pendingExit), count));
            }
            int after = j;
            if (!take) {
                after = vxMin(grid.firstAfter(exit), count);
                const Real d = skippedDepth(br, Real(vxMax(after - j, 0)), s.exponent);
                if (d <= depthLeft) {
                    depthLeft -= d;
                } else {
                    take = true;
                }
            }
            if (take) {
                // marchRay's processRun<true>(j, count, exit), then pre-integration's one more.
                int to = vxMax(j, vxMin(grid.firstAfter(exit), count));
                if (fp.preintegrate && to < count) ++to;
                add(j, to);
                j = to;
                // An opaque brick ends the ray by its exit (skip.h): nothing behind it is taken.
                if (endsRay(br, enter, exit, grid.step, s.exponent, fp.ertThreshold)) {
                    ended = true;
                    break;
                }
            } else if (after > j) {
                j = after;
            }
        }
        if (!ended) {
            if (pending) j = vxMax(j, vxMin(grid.firstAfter(pendingExit), count));
            // marchRay takes what rounding left after the walk, unless a coarse level found it transparent.
            add(j, tightenedEnd ? vxMax(j, vxMin(grid.firstAfter(tf), count)) : count);
        }
    }
    if (e > b) {
        runs->begin[n] = b;
        runs->end[n] = e;
        ++n;
    }
    runs->count = n;
}

/// runsPass for pixel (px, py), its ray set up here (one pass a launch); `start` gets the ray's
/// set-up for the integration pass (RunPiece::start).
template <class Real>
VX_HOSTDEV inline void runsPass(int px, int py, const FrameParams& fp, const RayInterval<Real>* coarse,
                                SampleRuns* runs, RayStart<Real>* start) {
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    *start = rayStartOf(s);
    runsPass(s, fp, coarse, runs);
}

/// Every skip pass of pixel (px, py) in turn, the ray set up once: the coarse levels tightened,
/// then the finest tightened (the TR's scheme, `keepGaps` false) or walked for its runs (the runs
/// scheme), the ray's samples written to `runs`. The same intervals and runs as the passes run
/// one launch a level (GpuSkipPasses: the CUDA backend can run this in one kernel instead).
/// `start` gets the ray's set-up for the integration pass (RunPiece::start).
template <class Real>
VX_HOSTDEV inline void skipPasses(int px, int py, const FrameParams& fp, bool keepGaps, SampleRuns* runs,
                                  RayStart<Real>* start) {
    const RaySetup<Real> s = setupRay<Real>(px, py, fp);
    *start = rayStartOf(s);
    RayInterval<Real> iv;
    const int last = fp.numSkipLevels - 1;
    for (int l = 0; l < last; ++l) tightenPass(s, fp, l, iv);
    if (keepGaps) {
        runsPass(s, fp, last > 0 ? &iv : nullptr, runs);
    } else {
        tightenPass(s, fp, last, iv, runs);
    }
}

/// The most pieces a ray is cut into (CudaRenderer::setRaySegments).
inline constexpr int kMaxRayPieces = 8;

/// Piece `segment` of `segments` of the integration pass (composite only) for one pixel: the
/// samples of its runs, counted through the runs and cut into `segments` pieces of (nearly) equal
/// length, so that as many threads integrate one long ray side by side (a lone frame's time is
/// that of its longest rays). `m.acc.c` is the piece's own pre-multiplied RGBA, front to back;
/// composeOver() joins the pieces. One piece is the whole pass, sample for sample.
///
/// advance() integrates a round of samples at a time (FrameParams::pieceRound), so that the pieces
/// of one ray can stop together: a piece ends at its own early ray termination, and also (stop())
/// once a piece in front of it has ended so, at the end of a round (integratePieces; the CUDA
/// kernel's lanes look with one ballot a round). What a stopped piece leaves out lies behind
/// α ≥ ert, as what one thread would leave out does; the samples a piece takes behind an opaque
/// front before it stops are the difference: the image differs from the uncut one by at most
/// 1 − ert per channel (plus rounding), and not at all with termination off.
template <class Sampler, class Tf, class Shade, class Real>
struct RunPiece {
    CompositeMarcher<Sampler, Tf, Shade, Real> m;
    const SampleRuns* runs = nullptr;  ///< in global memory on the device: read once a run
    int runCount = 0;         ///< runs->count
    int rayCount = 0;         ///< the ray's samples (RaySetup::count)
    int lo = 0, hi = 0;       ///< the piece's samples: ordinals lo … hi − 1 through the runs
    int k = 0;                ///< the run being integrated
    int ordinal = 0;          ///< samples of the runs before run k
    int j = -1;               ///< the next sample of run k; −1 before run k is entered
    int jEnd = 0;             ///< one past the piece's last sample in run k (once entered)
    int nextOrdinal = 0;      ///< samples of the runs up to and with run k (once entered)
    bool terminated = false;  ///< its own early ray termination ended it
    bool stopped = false;     ///< a piece in front of it ended so (stop())
    std::uint32_t skipped = 0;

    /// A round's samples under `fp` (FrameParams::pieceRound; 0: the whole piece at once).
    VX_HOSTDEV static int roundOf(const FrameParams& fp) { return fp.pieceRound > 0 ? fp.pieceRound : kWholePiece; }
    static constexpr int kWholePiece = 1 << 30;

    /// Piece `segment` of `segments` of the ray that the skip passes set up and kept in `ray`
    /// (skipPasses, or the last pass a launch), over its `runs`; with `runs` null (a thread past
    /// the image's edge) a piece with nothing to do.
    VX_HOSTDEV static RunPiece start(const RayStart<Real>& ray, const FrameParams& fp, const Sampler& sample,
                                     const SampleRuns* runs, int segment, int segments) {
        RunPiece p;
        if (runs == nullptr) return p;
        // setupRay's grid: anchored at 0, the ray re-based at its entry.
        p.m = CompositeMarcher<Sampler, Tf, Shade, Real>{&fp, &sample, ray.ray, shadeContextFor(ray.toLight, fp),
                                                         SampleGrid<Real>{Real(0), ray.jitter, Real(fp.step)},
                                                         ray.exponent};
        p.runs = runs;
        p.rayCount = ray.count;
        const int count = runs->count;
        if (ray.count <= 0 || count == 0) {
            if (ray.count > 0 && segment == 0) p.skipped = std::uint32_t(ray.count);
            return p;
        }
        p.runCount = count;
        int total = 0;
        for (int r = 0; r < count; ++r) total += runs->end[r] - runs->begin[r];
        p.lo = int(std::int64_t(total) * segment / segments);
        p.hi = int(std::int64_t(total) * (segment + 1) / segments);
        return p;
    }

    /// Whether samples are left to integrate.
    VX_HOSTDEV VX_ALWAYS_INLINE bool more() const { return ordinal < hi && k < runCount && !terminated && !stopped; }

    /// Integrates up to `budget` more samples; returns more().
    VX_HOSTDEV bool advance(int budget) {
        while (budget > 0 && more()) {
            if (j < 0) {  // run k: enter it where the piece begins, or pass it
                const int b = runs->begin[k], len = runs->end[k] - b;
                const int from = vxMax(lo, ordinal), to = vxMin(hi, ordinal + len);
                if (from >= to) {
                    ordinal += len;
                    ++k;
                    continue;
                }
                // The samples skipped before a run count for the piece that starts it, once it
                // gets there (the fused walk never reaches the gaps behind its early termination).
                if (ordinal >= lo) skipped += std::uint32_t(b - (k > 0 ? runs->end[k - 1] : 0));
                j = b + (from - ordinal);
                jEnd = b + (to - ordinal);
                nextOrdinal = ordinal + len;
            }
            // A piece or a run after a gap starts with pre-integration's previous sample fetched
            // anew, as the fused walk resumes after a skipped brick (CompositeMarcher::process);
            // a round's end inside a run keeps it (prevJ).
            const int first = j;
            terminated = m.template processRun<false>(j, vxMin(jEnd, j + budget), Real(0));
            budget -= j - first;
            if (!terminated && j >= jEnd) {
                ordinal = nextOrdinal;
                ++k;
                j = -1;
            }
        }
        return more();
    }

    /// Ends the piece because a piece in front of it has terminated.
    VX_HOSTDEV void stop() { stopped = true; }

    /// The piece's counts; `last`: it is the ray's last piece, which also counts the samples after
    /// the last run as skipped unless the ray ended before them.
    VX_HOSTDEV PixelStats stats(bool last) const {
        PixelStats st;
        st.taken = m.taken;
        st.visible = m.visible;
        st.skipped = skipped;
        if (last && runCount > 0 && rayCount > 0 && !terminated && !stopped)
            st.skipped += std::uint32_t(rayCount - runs->end[runCount - 1]);
        return st;
    }
};

/// Front-to-back composition of a ray's pieces: `back` seen through `front`.
template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Vec4<Real> composeOver(const Vec4<Real>& front, const Vec4<Real>& back) {
    const Real t = Real(1) - front.w;
    return Vec4<Real>{front.x + t * back.x, front.y + t * back.y, front.z + t * back.z, front.w + t * back.w};
}

/// The integration pass of one ray in `segments` pieces (RunPiece), as the CUDA kernel runs them
/// on neighbouring lanes: round after round each piece with samples left integrates
/// FrameParams::pieceRound more, then every piece behind one that has terminated stops (with
/// pieceRound 0 each piece runs to its own end in one round). Returns the pieces composited
/// front to back in `c`; `perPiece` (optional, `segments` entries) gets each piece's counts.
/// `ray` and `runs`: what the skip passes kept of the ray (skipPasses).
template <class Sampler, class Tf, class Shade, class Real>
VX_HOSTDEV inline PixelStats integratePieces(const RayStart<Real>& ray, const FrameParams& fp, const Sampler& sample,
                                             const SampleRuns* runs, int segments, Vec4<Real>& c,
                                             PixelStats* perPiece = nullptr) {
    using Piece = RunPiece<Sampler, Tf, Shade, Real>;
    Piece pieces[kMaxRayPieces];
    segments = vxMax(1, vxMin(segments, kMaxRayPieces));
    bool going = false;
    for (int k = 0; k < segments; ++k) {
        pieces[k] = Piece::start(ray, fp, sample, runs, k, segments);
        going = going || pieces[k].more();
    }
    const int round = Piece::roundOf(fp);
    while (going) {
        going = false;
        for (int k = 0; k < segments; ++k)
            if (pieces[k].more()) pieces[k].advance(round);
        bool frontEnded = false;
        for (int k = 0; k < segments; ++k) {
            if (frontEnded && fp.pieceRound > 0 && pieces[k].more()) pieces[k].stop();
            frontEnded = frontEnded || pieces[k].terminated;
            going = going || pieces[k].more();
        }
    }
    PixelStats stats;
    c = Vec4<Real>{};
    for (int k = 0; k < segments; ++k) {
        c = composeOver(c, pieces[k].m.acc.c);
        const PixelStats ps = pieces[k].stats(k == segments - 1);
        if (perPiece) perPiece[k] = ps;
        stats.taken += ps.taken;
        stats.skipped += ps.skipped;
        stats.visible += ps.visible;
    }
    return stats;
}

/// Every pass for one pixel in turn, for tests and for a backend without separate launches: the
/// TR's passes (`runs` false) or the runs scheme's, then the integration pass in `segments`
/// pieces, composited front to back. `runCount` (optional) gets the ray's number of runs. Falls
/// back to renderPixel where breadth-first does not apply (no skip levels, or a scalar mode,
/// whose skipping rules depend on the running value).
template <class Sampler, class Tf, class Mode, class Shade, class Real>
VX_HOSTDEV inline PixelStats renderPixelBreadthFirst(int i, const FrameParams& fp, const Sampler& sample,
                                                     float* rgba, bool runs = false, int segments = 1,
                                                     int* runCount = nullptr) {
    if constexpr (!Mode::kComposite) {
        return renderPixel<Sampler, Tf, Mode, Shade, Real>(i, fp, sample, rgba);
    } else {
        if (fp.numSkipLevels == 0) return renderPixel<Sampler, Tf, Mode, Shade, Real>(i, fp, sample, rgba);
        const int px = i % fp.width, py = i / fp.width;
        SampleRuns sr;
        RayStart<Real> start;
        skipPasses<Real>(px, py, fp, runs, &sr, &start);
        if (runCount) *runCount = sr.count;
        Vec4<Real> whole;
        const PixelStats stats = integratePieces<Sampler, Tf, Shade, Real>(start, fp, sample, &sr, segments, whole);
        storePixel(whole, rgba);
        return stats;
    }
}

}  // namespace vx
