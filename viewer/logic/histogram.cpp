#include "histogram.h"

namespace vx::viewer {

ValueHistogram histogramOf(const net::VolumeMeta& meta) {
    ValueHistogram h;
    const std::size_t bins = meta.histogram.size();
    if (bins == 0) return h;
    // A constant volume has all its voxels in bin 0: give the bins a width all the same.
    const double lo = meta.histogramMin;
    const double width = meta.histogramMax > lo ? (meta.histogramMax - lo) / double(bins) : 1.0 / double(bins);
    for (std::size_t k = 0; k <= bins; ++k) h.edges.push_back(k == bins && meta.histogramMax > lo ? meta.histogramMax
                                                                                                 : lo + width * double(k));
    h.counts.assign(meta.histogram.begin(), meta.histogram.end());
    return h;
}

}  // namespace vx::viewer
