#pragma once
// Image metrics for reference comparisons, with their thresholds named in one place (DESIGN.md §8),
// and the failure artefacts (reference, rendered, difference) a reviewer needs.
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "vx/codec/png.h"

namespace vx::test {

/// RGB images in [0, 1], W·H·3, row 0 at the top.
struct RgbImage {
    int width = 0, height = 0;
    std::vector<float> rgb;
};

struct ImageDiff {
    double psnrDb = 0;     ///< 10·log10(1 / MSE) over all channels; +inf when identical
    double maxAbs = 0;     ///< largest per-channel difference
    double meanAbs = 0;    ///< mean per-channel difference
    double meanSigned = 0; ///< mean (rendered − reference): a bias, e.g. one renderer darker overall
};

inline ImageDiff compareImages(const RgbImage& reference, const RgbImage& rendered) {
    ImageDiff d;
    double se = 0, sa = 0, ss = 0;
    const std::size_t n = reference.rgb.size();
    for (std::size_t i = 0; i < n; ++i) {
        const double e = double(rendered.rgb[i]) - double(reference.rgb[i]);
        se += e * e;
        sa += std::abs(e);
        ss += e;
        d.maxAbs = std::max(d.maxAbs, std::abs(e));
    }
    const double mse = se / double(n);
    d.psnrDb = mse > 0 ? 10.0 * std::log10(1.0 / mse) : INFINITY;
    d.meanAbs = sa / double(n);
    d.meanSigned = ss / double(n);
    return d;
}

// Thresholds of the VTK reference comparisons (issue: PSNR ≥ 40 dB for MIP, ≥ 32 dB for composite
// and shaded composite).
inline constexpr double kVtkMipMinPsnrDb = 40.0;
inline constexpr double kVtkCompositeMinPsnrDb = 32.0;

inline Image8 toImage8(const RgbImage& im) {
    Image8 out{im.width, im.height, 3, std::vector<std::uint8_t>(im.rgb.size())};
    for (std::size_t i = 0; i < im.rgb.size(); ++i)
        out.pixels[i] = static_cast<std::uint8_t>(std::lround(std::fmin(std::fmax(im.rgb[i], 0.f), 1.f) * 255.f));
    return out;
}

/// Writes NAME_reference.png, NAME_rendered.png and NAME_diff.png (|difference| × 8) into `dir`.
inline void writeComparison(const std::filesystem::path& dir, const std::string& name, const RgbImage& reference,
                            const RgbImage& rendered) {
    std::filesystem::create_directories(dir);
    writePng(dir / (name + "_reference.png"), toImage8(reference));
    writePng(dir / (name + "_rendered.png"), toImage8(rendered));
    RgbImage diff = reference;
    for (std::size_t i = 0; i < diff.rgb.size(); ++i) diff.rgb[i] = std::fabs(rendered.rgb[i] - reference.rgb[i]) * 8.f;
    writePng(dir / (name + "_diff.png"), toImage8(diff));
}

}  // namespace vx::test
