#pragma once
// The volume's value histogram for the TF editor, measured through the protocol itself: the
// protocol's VolumeInfo carries only the value range, so the viewer renders it. With a transfer
// function that is a faint box over one bin (α ≪ 1, so nothing in front hides anything), a ray's
// accumulated colour is proportional to the length of the ray inside that bin's values; summed
// over an orthographic image that covers the whole volume, it is proportional to the volume of
// the bin's values. Each render measures three bins at once (red, green and blue boxes) and comes
// back as float32, so faint sums are not lost to 8-bit quantisation.
#include <vector>

#include "state/view_state.h"
#include "vx/net/client.h"
#include "vx/tf/transfer_function.h"

namespace vx::viewer {

struct HistogramPlan {
    std::vector<double> edges;              ///< bins + 1 values; bin k is [edges[k], edges[k+1])
    std::vector<TransferFunction> tfs;      ///< one per render
    std::vector<std::array<int, 3>> bins;   ///< the bins each render measures in R, G and B
    net::RenderRequest request;             ///< tfId left 0; the caller stores each TF first
};

/// α of each box, per mm: small enough that a ray through 500 mm of one bin keeps 95 % of its
/// transmittance, large enough for float32 sums.
inline constexpr double kHistogramAlpha = 1e-4;

/// `bins` (a multiple of 3) equal bins over the volume's value range, measured on a `size`² image.
HistogramPlan planHistogram(const VolumeGeometry& volume, int bins = 48, int size = 48);
/// Adds the R, G and B sums of one float frame (premultiplied RGBA) to its three bins.
void accumulateHistogram(const HistogramPlan& plan, std::size_t render, const std::vector<float>& rgba,
                         std::vector<double>& counts);

}  // namespace vx::viewer
