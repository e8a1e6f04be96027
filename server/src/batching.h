#pragma once
// Which queued frames may share one launch (Frontend::dispatch gathers them; a GPU device renders
// them with CudaRenderer::submitBatch, which takes one kernel configuration, one image size and one
// set of segment tables for all of them, and up to CudaRenderer::kMaxTfsPerBatch TFs — one only
// over a label volume, whose segment tables are built from it). Anything else a frame may differ
// in — camera, step, ERT, jitter, clip planes, TF — each frame of a launch carries for itself.
#include <algorithm>
#include <vector>

#include "messages.h"
#include "vx/kernels/cuda_renderer.h"

namespace vx::server {

inline bool batchable(const RenderJob& a, const RenderJob& b) {
    const RenderOptions &x = a.options, &y = b.options;
    const bool rawA = a.codec == voxcast::v1::CODEC_RAW_FLOAT,
               rawB = b.codec == voxcast::v1::CODEC_RAW_FLOAT;
    return rawA == rawB && a.seriesId == b.seriesId && (!a.labelled || a.tf == b.tf) && x.mode == y.mode &&
           x.shade == y.shade && x.preintegrate == y.preintegrate && x.float64 == y.float64 &&
           a.hardwareSampler == b.hardwareSampler && x.width == y.width && x.height == y.height &&
           x.skip == y.skip &&
           // Hidden labels sorted by the frontend, segment TFs by label and shared per content:
           // equal visibility and TFs compare equal here, and any difference keeps the frames
           // apart.
           x.hiddenLabels == y.hiddenLabels && a.segmentTfs == b.segmentTfs;
}

/// Whether `next` may join `batch` (at most `maxFrames`): batchable with its first frame, and its
/// TF one of the batch's or the batch still short of `maxTfs` TFs (at most
/// CudaRenderer::kMaxTfsPerBatch; TFs are shared per content, Frontend::sharedTf, so identity is
/// content).
inline bool joins(const RenderBatch& batch, const RenderJob& next, int maxFrames,
                  std::size_t maxTfs = CudaRenderer::kMaxTfsPerBatch) {
    if (int(batch.size()) >= maxFrames || !batchable(batch.front(), next)) return false;
    std::vector<const TransferFunction*> tfs;
    for (const RenderJob& j : batch)
        if (std::find(tfs.begin(), tfs.end(), j.tf.get()) == tfs.end()) tfs.push_back(j.tf.get());
    return std::find(tfs.begin(), tfs.end(), next.tf.get()) != tfs.end() ||
           tfs.size() < std::min(maxTfs, CudaRenderer::kMaxTfsPerBatch);
}

}  // namespace vx::server
