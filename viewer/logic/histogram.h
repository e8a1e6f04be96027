#pragma once
// The volume's value histogram for the TF editor: the exact counts that the server computes once
// per series and sends in VolumeInfo (voxcast.proto, VolumeInfo.histogram), as bin edges and counts.
#include <vector>

#include "vx/net/client.h"

namespace vx::viewer {

struct ValueHistogram {
    std::vector<double> edges;   ///< counts.size() + 1 values; bin k is [edges[k], edges[k+1]), the last closed
    std::vector<double> counts;  ///< voxels per bin
    bool empty() const { return counts.empty(); }
};

/// The histogram of an opened series; empty when the server sent none (one older than protocol
/// 1.1), and the TF editor then draws the keypoints alone.
ValueHistogram histogramOf(const net::VolumeMeta& meta);

}  // namespace vx::viewer
