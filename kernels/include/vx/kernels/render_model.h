#pragma once
/// @file render_model.h
/// What the ray caster's frames converge to, named for the caches of converged renders (`voxcast
/// bench --sweep`, vx_cpu_peer_bench): a cached reference is found only under the model that
/// rendered it. Bump it with any change that moves a converged image.

namespace vx {

/// 2 (2026-12-24): shaded pre-integrated segments are lit at their midpoint (march.h,
/// CompositeMarcher::shadingPoint); 1: at their far end.
inline constexpr const char* kRenderModel = "2";

}  // namespace vx
