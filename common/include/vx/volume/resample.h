#pragma once
/// @file resample.h
/// Trilinear resampling of a volume onto a grid of other dimensions over the same box: the corner
/// voxel centres stay where they are (index 0 ↦ 0, n−1 ↦ n'−1), so the physical extent is kept and
/// the spacing changes by (n−1)/(n'−1). Used for isotropic VTK reference renders and for the
/// benchmarks' 512³ torso ("resampled along z to 512 slices, trilinear" — say so when reporting).

#include <array>

#include "vx/volume/volume.h"

namespace vx {

/// Resamples `volume` to `dims` (each ≥ 2, or equal to the source's 1) with trilinear weights in
/// double; integer types are rounded to nearest. Metadata is kept; the id gets a "@WxHxD" suffix.
Volume resampleTrilinear(const Volume& volume, const std::array<int, 3>& dims);

/// The dimensions that make the voxels as close to `spacingMm` as the box allows, per axis.
std::array<int, 3> dimsForSpacing(const Volume& volume, double spacingMm);

}  // namespace vx
