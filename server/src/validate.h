#pragma once
// Validation of every field of a request (DESIGN.md §5 "Bad input"): what the frontend checks before
// anything is queued. Pure functions over the decoded protobuf, shared with the fuzz target.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "voxcast.pb.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/segment_stats.h"

namespace vx::server {

struct Invalid {
    voxcast::v1::ErrorCode code = voxcast::v1::ERROR_INVALID_ARGUMENT;
    std::string message;
};

struct RenderLimits {
    int maxImageSide = 4096;
};

/// The render options of a Render request (defaults filled in), or the first problem: P not 16
/// finite numbers or not invertible, a size of 0 or above the limit, an unknown mode or codec, a
/// bad step, ERT threshold, quality, plane count or plane. Uses vx::validateRenderOptions.
std::variant<RenderOptions, Invalid> toRenderOptions(const voxcast::v1::Render& r,
                                                     const RenderLimits& limits);

/// What a Render asks of the series' segments (Render.hidden_labels, Render.segment_tfs), each
/// list sorted by label, so that equal requests compare equal (batching).
struct SegmentOrder {
    std::vector<int> hiddenLabels;
    std::vector<std::pair<int, std::uint32_t>> tfIds;  ///< label, the stored tf_id it takes
};

/// The segment fields of a Render of a series whose label map holds `segments` (nullptr: the series
/// has no label map), or the first problem: more than kMaxSegmentEntries entries in a field,
/// segments in a mode other than composite or for a series without a label map, a label listed twice
/// in a field, a label that is neither 0 (the background) nor one of `segments`. The tf ids are the
/// caller's to look up (ERROR_UNKNOWN_TF), then checkSegmentTfUnits.
std::variant<SegmentOrder, Invalid> toSegmentOrder(const voxcast::v1::Render& r,
                                                   const std::vector<SegmentStats>* segments);

/// The first segment TF whose unit distance is not the frame TF's, as an ERROR_INVALID_ARGUMENT
/// (the renderer corrects opacity with one exponent per ray); nullopt when all share it.
std::optional<Invalid> checkSegmentTfUnits(
    const TransferFunction& frameTf,
    const std::vector<std::pair<int, std::shared_ptr<const TransferFunction>>>& segmentTfs);

/// What a Navigate asks for (the frontend checks that the session opened the series).
struct NavigateOrder {
    std::string seriesId;
    int label = 0;
    int width = 0, height = 0;
};

/// The order of a Navigate, or the first problem: an image size of 0 or above the limit (as
/// Render's), label 0 (the background is no segment).
std::variant<NavigateOrder, Invalid> toNavigateOrder(const voxcast::v1::Navigate& n, const RenderLimits& limits);

/// The statistics of the segment a Navigate names, among `segments` (the series' label map;
/// nullptr: it has none), or ERROR_INVALID_ARGUMENT for a series without a label map or a label
/// it does not hold.
std::variant<SegmentStats, Invalid> navigationTarget(const NavigateOrder& order,
                                                     const std::vector<SegmentStats>* segments);

/// The transfer function of a SetTransferFunction (1 … kMaxTfPoints points, sorted, finite, colours
/// pre-multiplied), or the problem.
std::variant<TransferFunction, Invalid> toTransferFunction(const voxcast::v1::SetTransferFunction& s);

/// What an OpenVolume asks for.
struct OpenOrder {
    std::string seriesId;
    bool wantProgress = false;  ///< LoadProgress replies while it loads
};

/// The order of an OpenVolume, or ERROR_UNKNOWN_SERIES for an id no catalog can hold (plausibleId).
std::variant<OpenOrder, Invalid> toOpenOrder(const voxcast::v1::OpenVolume& o);

/// ERROR_UNKNOWN_SERIES for `id`, whether no catalog could hold it or this one does not.
Invalid unknownSeries(const std::string& id);

/// A series id as a client may send it: 1 … kMaxIdBytes printable ASCII characters.
bool plausibleId(const std::string& id);

}  // namespace vx::server
