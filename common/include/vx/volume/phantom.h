#pragma once
/// @file phantom.h
/// A CT-like phantom generated in code, for machines without the real data (a user's clone) and for
/// tests: air, a body of fat and soft tissue, organs, lungs, contrast-filled vessels, spine and ribs,
/// a couch, and scanner-like noise. Values are Hounsfield units (int16); geometry is axial LPS.

#include <array>
#include <cstdint>

#include "vx/volume/volume.h"

namespace vx {

struct PhantomOptions {
    std::array<int, 3> dims{256, 256, 160};
    Vec3d spacingMm{1.4, 1.4, 2.0};
    double noiseSigmaHu = 12.0;  ///< Gaussian noise, as a CT's quantum noise (≈ 10–20 HU)
    std::uint32_t seed = 20101;  ///< fixed seed: the same phantom on every machine
};

/// Builds the phantom. Deterministic for given options.
Volume makeCtPhantom(const PhantomOptions& options = {});

}  // namespace vx
