#pragma once
// Named tolerances of the randomized properties, each with its reason (docs/ACCURACY.md repeats
// this table with the measured worst cases of vx_stress_random).

#include "vx/kernels/cpu_renderer.h"

namespace vx::stress {

/// Skipping on vs off: DESIGN.md §4 "images with skipping on and off must agree to 1/255"
/// (samples are identical; only opaque-brick termination may end a ray at a different sample).
inline constexpr float kSkipTol = 1.0f / 255.0f;

/// float32 vs float64 on random scenes without TF steps, worst channel. Both paths integrate the
/// same samples (ray setup and count in double); float32 moves sample positions by ≲ 1e-6 voxel
/// (λ ≤ ~200 voxels), times gradients ≤ ~3e4 HU/voxel, times TF slopes ≤ 0.012 α/HU: ≲ 4e-4 α per
/// sample in the worst corner of the generator, mostly far less; plus float32 normals in shading.
/// Measured worst over 20000 scenes: see docs/ACCURACY.md; 1e-4 (as render_precision_test.cpp)
/// leaves ≥ 5× margin while a lost correction, a wrong cast or a flipped sample is far above it.
inline constexpr float kRandomF32Tol = 1e-4f;

/// kRandomF32Tol plus, with early ray termination on, the 1 − θ that a sample's rounding can
/// add or drop when it moves α across θ (measured: 0.0325 at θ = 0.95, seed 10923).
inline float f32Tol(const RenderOptions& o) {
    return kRandomF32Tol + (o.ertThreshold < 1.0f ? 1.0f - o.ertThreshold : 0.0f);
}

/// A nudge of 1e-7 pixel and 1e-9 rad moves samples by ≲ 1e-7 voxel: the image is continuous in
/// the camera except where a sample crosses early ray termination (an ERT of θ drops ≤ 1 − θ of
/// what follows) — so the tolerance is 1 − θ plus 1e-3 for the continuous part.
inline float perturbationTol(const RenderOptions& o) {
    return (o.ertThreshold < 1.0f ? 1.0f - o.ertThreshold : 0.0f) + 1e-3f;
}

/// One 0.013-voxel step of the sub-voxel sweep (stress_property_test.cpp): Lipschitz bound 0.01.
inline constexpr double kSweepStepTol = 0.01;

}  // namespace vx::stress
