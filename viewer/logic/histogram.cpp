#include "histogram.h"

#include <stdexcept>

namespace vx::viewer {

HistogramPlan planHistogram(const VolumeGeometry& volume, int bins, int size) {
    if (bins < 3 || bins % 3 != 0) throw std::invalid_argument("the histogram needs a multiple of 3 bins");
    HistogramPlan plan;
    // The renderer reads the TF from a table of finite resolution, so a box's edge is blurred over
    // an entry or two: the outer edges lie a margin beyond the range, or the extreme values (air,
    // the brightest bone) would sit on a blurred edge.
    const double range = volume.valueMax > volume.valueMin ? volume.valueMax - volume.valueMin : 1.0;
    const double lo = volume.valueMin - 0.02 * range;
    const double hi = volume.valueMin + range * 1.02;
    for (int k = 0; k <= bins; ++k) plan.edges.push_back(lo + (hi - lo) * k / bins);
    // Render j measures bins j, j + n/3 and j + 2n/3: boxes that never touch, so every step in the
    // function is a plain pair of points at one x.
    const int renders = bins / 3;
    const double a = kHistogramAlpha;
    for (int j = 0; j < renders; ++j) {
        std::array<int, 3> b{j, j + renders, j + 2 * renders};
        std::vector<TfPoint> pts;
        for (int c = 0; c < 3; ++c) {
            const double x0 = plan.edges[std::size_t(b[std::size_t(c)])];
            const double x1 = plan.edges[std::size_t(b[std::size_t(c)] + 1)];
            const TfPoint on{x0, a, c == 0 ? a : 0, c == 1 ? a : 0, c == 2 ? a : 0};
            pts.push_back({x0, 0, 0, 0, 0});
            pts.push_back(on);
            TfPoint off = on;
            off.x = x1;
            pts.push_back(off);
            pts.push_back({x1, 0, 0, 0, 0});
        }
        plan.tfs.emplace_back(std::move(pts), 1.0, "histogram");
        plan.bins.push_back(b);
    }
    // Orthographic, from the front, framing the bounding sphere: every voxel lies on some ray and
    // every pixel weighs the same area.
    ViewState s;
    s.volume = volume;
    s.camera = namedViewCamera(NamedView{}, volume, size, size);
    s.camera.parallelProjection = true;
    s.camera.parallelScale = patientRadius(volume);
    s.quality.shade = false;
    s.quality.preintegrate = false;
    plan.request = toRenderRequest(s, {size, size, false, 1.0f}, 0);
    plan.request.codec = net::Codec::RawFloat;
    // Skipping classifies bricks against θ = 0.002, far above these boxes; ERT never triggers.
    plan.request.skip = false;
    plan.request.ertThreshold = 1.0f;
    return plan;
}

void accumulateHistogram(const HistogramPlan& plan, std::size_t render, const std::vector<float>& rgba,
                         std::vector<double>& counts) {
    counts.resize(plan.edges.size() - 1, 0.0);
    double sum[3] = {0, 0, 0};
    for (std::size_t i = 0; i + 3 < rgba.size(); i += 4)
        for (int c = 0; c < 3; ++c) sum[c] += rgba[i + std::size_t(c)];
    for (int c = 0; c < 3; ++c) counts[std::size_t(plan.bins[render][std::size_t(c)])] += sum[c];
}

}  // namespace vx::viewer
