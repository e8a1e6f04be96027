#pragma once
/// @file frame_params.h
/// FrameParams: the one trivially copyable struct every kernel reads (STYLE.md G3), filled by a
/// backend's host code per frame. Everything is in volume index space unless named otherwise.

#include <cstdint>
#include <limits>
#include <type_traits>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/geometry/clip.h"
#include "vx/tf/tf_lut.h"

namespace vx {

/// Integration modes, in VTK's vocabulary (vtkVolumeMapper blend modes).
enum class IntegrationMode : int {
    Composite = 0,         ///< front-to-back alpha blending of TF(sample)
    MaximumIntensity = 1,  ///< TF(max sample), α as it is
    MinimumIntensity = 2,  ///< TF(min sample), α as it is
    AverageIntensity = 3,  ///< TF(mean sample), α as it is
};

/// How a ray evaluates its composite samples (CompositeMarcher::processRun): one at a time, or in
/// batches of 2 (shaded) or 4 whose fetches and table reads are in flight together. The samples,
/// their order and every bit of the image are the same either way. Batches keep more of a ray's
/// fetches in flight, the more so along culled stretches; on the GPU they pay with the hardware
/// sampler once the batch lives in registers, except in the fused walk (sampleBatchingFor,
/// sixteenth session; with the batch in local memory they had been up to 44 % slower). (A third
/// way, culled stretches looked ahead 4 samples at a time, was measured 1.7–5× slower on the GPU
/// and removed: docs/BENCHMARKS.md, thirteenth session; so was a fourth, visible samples deferred
/// until a quorum of the warp's lanes had one, slower in the nineteenth session at every quorum (but
/// within 2 % on Native's batches): the warp's idle lanes are those whose rays have ended, not
/// those waiting beside a shading one.)
enum class SampleBatching : std::uint8_t { Single, Batched };

/// The most pyramid levels a frame can carry.
inline constexpr int kMaxSkipLevels = 4;

/// Brick classification per transfer function.
enum BrickClass : std::uint8_t { kBrickTransparent = 0, kBrickVisible = 1 };

/// One level of the min/max pyramid: brick (bx, by, bz) covers the continuous index box
/// [b·B, (b+1)·B] per axis (clipped by the volume box).
/// @warning minMax holds the range over the brick's voxels plus a one-voxel apron on every side,
/// so a trilinear sample anywhere in the brick, and its gradient taps, lie in [min, max].
struct SkipLevelView {
    const float* minMax = nullptr;            ///< 2 per brick: min, max (x fastest)
    const std::uint8_t* occupancy = nullptr;  ///< BrickClass per brick for the current TF
    /// Per brick, a bound of the TF's α (per unitDistance mm) over the brick's value range: for a
    /// visible brick the lower bound, which lets an opaque brick end the ray where early
    /// termination would; for a transparent brick the upper bound (< θ, maybe > 0), which the
    /// ray's skip budget is charged with (skip.h, kSkipOpticalDepthBudget). Null: neither.
    const float* minOpacity = nullptr;
    int nbx = 0, nby = 0, nbz = 0;
    int brickSize = 0;  ///< B, voxels
    VX_HOSTDEV int index(int bx, int by, int bz) const { return (bz * nby + by) * nbx + bx; }
};

/// The most segments (distinct labels, the background included) a label volume may hold: the
/// kernels read each voxel's segment as a uint8 index (segments.h maps label values to indices).
inline constexpr int kMaxSegments = 256;

/// Segments (TR §7, DESIGN.md §3 "Segments"): the label volume on the volume's grid, as a dense
/// segment index per voxel, and per segment the TF table it is classified with, or hidden.
/// Composite only; the scalar modes ignore segments. `index` null: no segments (the plain TF kinds).
/// @warning Tables k = 0, 1, … share n, lo, scale and unitDistance: table k's entries start at
/// tf1d.rgba + k·tf1d.n (and tf2d.rgba + k·tf2d.n², when pre-integrating).
struct SegmentsView {
    const std::uint8_t* index = nullptr;  ///< per voxel its segment index, x fastest
    std::int16_t table[kMaxSegments] = {};  ///< per segment index its table, −1: hidden
    TfLut1DView tf1d;                       ///< table 0
    TfLut2DView tf2d;                       ///< table 0 (pre-integration)
    VX_HOSTDEV VX_ALWAYS_INLINE TfLut1DView lut1D(int k) const {
        TfLut1DView v = tf1d;
        v.rgba += static_cast<long long>(k) * v.n;
        return v;
    }
    VX_HOSTDEV VX_ALWAYS_INLINE TfLut2DView lut2D(int k) const {
        TfLut2DView v = tf2d;
        v.rgba += static_cast<long long>(k) * v.n * v.n;
        return v;
    }
};

struct FrameParams {
    Mat4d invP;               ///< image → volume (P⁻¹)
    Mat4d indexToPatient;     ///< M: volume index → patient LPS mm
    Mat4d gradientToPatient;  ///< (M⁻¹)ᵀ: index-space gradient → patient-space gradient
    int width = 0, height = 0;
    int nx = 0, ny = 0, nz = 0;  ///< volume dims

    IntegrationMode mode = IntegrationMode::Composite;
    bool preintegrate = false;
    bool shade = false;
    float step = 0.5f;          ///< Δ, index units along the normalised index-space direction
    float ertThreshold = 1.0f;  ///< stop compositing once α ≥ this; 1 = off

    int numPlanes = 0;
    Vec4d planes[kMaxClipPlanes];  ///< visible iff π·(p, 1) > 0, volume index space

    TfLut1DView tf1d;
    TfLut2DView tf2d;  ///< valid when preintegrate
    /// Composite: a sample whose value (a pre-integrated segment whose two values) lies below
    /// transparentBelow, or above transparentAbove, reads table entries that are all exactly 0,
    /// so classification returns transparent without reading them — the same result, one
    /// dependent table fetch fewer per such sample (setTransparentValues; ∓∞: none). Segment
    /// tables (TfSegmented) do not use them.
    float transparentBelow = -std::numeric_limits<float>::infinity();
    float transparentAbove = std::numeric_limits<float>::infinity();

    const float* jitter = nullptr;  ///< jitterSize² values in [0, 1); null = no jitter
    int jitterSize = 0;

    /// How composite samples are evaluated: Batched is the CPU's (out-of-order cores overlap the
    /// batch's chains); the CUDA backend sets its renderer's choice (by default sampleBatchingFor).
    /// The same image either way.
    SampleBatching sampleBatching = SampleBatching::Batched;

    /// Rays integrated in pieces (breadth_first.h, RunPiece): the samples a piece integrates
    /// between looks at the pieces in front of it, stopping once one of them has ended by early
    /// ray termination; 0: no looks, each piece runs to its own end (the pieces of the tenth to
    /// thirteenth sessions, the benchmark's baseline). The CUDA backend sets its renderer's choice.
    /// 32: on the H100, lone 512² frames 1–4 % faster than 8 on Internal, Muscle and Bones in two
    /// sessions' runs (sixteenth and seventeenth), Native within −2…+1 %.
    int pieceRound = 32;

    int numSkipLevels = 0;                     ///< 0 = skipping off
    SkipLevelView skipLevels[kMaxSkipLevels];  ///< coarse to fine

    /// Segments (label volume and per-segment tables); segments.index null: none. With segments
    /// the skip levels' classification is the segments' (hidden segments count as empty).
    SegmentsView segments;
};

static_assert(std::is_trivially_copyable_v<FrameParams>);
static_assert(std::is_trivially_copyable_v<SkipLevelView>);
static_assert(std::is_trivially_copyable_v<SegmentsView>);

}  // namespace vx
