#pragma once
// Which queued frames may share one launch (Frontend::dispatch gathers them; a GPU device renders
// them with CudaRenderer::renderBatch, which takes one TF, one kernel configuration, one image size
// and one set of segment tables for all of them). Anything a frame may differ in besides these —
// camera, step, ERT, jitter, clip planes — each frame of a launch carries for itself.
#include "messages.h"

namespace vx::server {

inline bool batchable(const RenderJob& a, const RenderJob& b) {
    const RenderOptions &x = a.options, &y = b.options;
    const bool rawA = a.codec == voxcast::v1::CODEC_RAW_FLOAT,
               rawB = b.codec == voxcast::v1::CODEC_RAW_FLOAT;
    return rawA == rawB && a.seriesId == b.seriesId && a.tf == b.tf && x.mode == y.mode &&
           x.shade == y.shade && x.preintegrate == y.preintegrate && x.float64 == y.float64 &&
           a.hardwareSampler == b.hardwareSampler && x.width == y.width && x.height == y.height &&
           x.skip == y.skip &&
           // Hidden labels sorted by the frontend, segment TFs by label and shared per content:
           // equal visibility and TFs compare equal here, and any difference keeps the frames
           // apart.
           x.hiddenLabels == y.hiddenLabels && a.segmentTfs == b.segmentTfs;
}

}  // namespace vx::server
