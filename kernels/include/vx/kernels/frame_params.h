#pragma once
/// @file frame_params.h
/// FrameParams: the one trivially copyable struct every kernel reads (STYLE.md G3), filled by a
/// backend's host code per frame. Everything is in volume index space unless named otherwise.

#include <cstdint>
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

    const float* jitter = nullptr;  ///< jitterSize² values in [0, 1); null = no jitter
    int jitterSize = 0;

    /// GPU only (the CPU always batches): composite samples evaluated in batches, several fetches
    /// in flight per ray (CompositeMarcher::batched). The same samples and arithmetic either way.
    bool batchSamples = false;

    int numSkipLevels = 0;                     ///< 0 = skipping off
    SkipLevelView skipLevels[kMaxSkipLevels];  ///< coarse to fine
};

static_assert(std::is_trivially_copyable_v<FrameParams>);
static_assert(std::is_trivially_copyable_v<SkipLevelView>);

}  // namespace vx
