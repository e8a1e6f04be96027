#include "validate.h"

#include <algorithm>
#include <cmath>

#include "vx/net/protocol.h"

namespace vx::server {

namespace v1 = voxcast::v1;

namespace {
Invalid invalid(std::string m) { return Invalid{v1::ERROR_INVALID_ARGUMENT, std::move(m)}; }
}  // namespace

bool plausibleId(const std::string& id) {
    if (id.empty() || id.size() > net::kMaxIdBytes) return false;
    for (unsigned char c : id)
        if (c < 0x20 || c > 0x7e) return false;
    return true;
}

Invalid unknownSeries(const std::string& id) {
    return Invalid{v1::ERROR_UNKNOWN_SERIES,
                   "No series with id '" + id.substr(0, 80) + "' in the catalog (ListSeries lists them)."};
}

std::variant<OpenOrder, Invalid> toOpenOrder(const v1::OpenVolume& o) {
    if (!plausibleId(o.series_id())) return unknownSeries(o.series_id());
    return OpenOrder{o.series_id(), o.want_progress()};
}

namespace {
/// The image size of a Render or a Navigate: 1 … the server's --max-image-side a side.
std::optional<Invalid> checkImageSize(std::uint32_t width, std::uint32_t height, const RenderLimits& limits) {
    const int maxSide = std::min(limits.maxImageSide, kMaxImageSide);
    if (width == 0 || height == 0 || width > std::uint32_t(maxSide) || height > std::uint32_t(maxSide))
        return invalid("The image size " + std::to_string(width) + "x" + std::to_string(height) +
                       " is outside 1 … " + std::to_string(maxSide) +
                       " pixels a side (this server's --max-image-side).");
    return std::nullopt;
}
}  // namespace

std::variant<RenderOptions, Invalid> toRenderOptions(const v1::Render& r, const RenderLimits& limits) {
    RenderOptions o;
    if (r.projection_size() != 16)
        return invalid("The projection P must have exactly 16 numbers (row-major); it has " +
                       std::to_string(r.projection_size()) + ".");
    for (int i = 0; i < 16; ++i) o.projection.m[i / 4][i % 4] = r.projection(i);
    if (auto bad = checkImageSize(r.width(), r.height(), limits)) return *bad;
    o.width = int(r.width());
    o.height = int(r.height());
    if (!v1::Mode_IsValid(r.mode())) return invalid("Unknown integration mode " + std::to_string(r.mode()) + ".");
    o.mode = static_cast<IntegrationMode>(int(r.mode()));
    if (!v1::Codec_IsValid(r.codec())) return invalid("Unknown codec " + std::to_string(r.codec()) + ".");
    if (r.codec() == v1::CODEC_JPEG && r.quality() > 100)
        return invalid("JPEG quality must lie in 1 … 100 (0: the server's default).");
    if (r.codec() == v1::CODEC_RAW_FLOAT && r.quality() > 19)
        return invalid("The zstd level of a raw-float frame must lie in 1 … 19 (0: the default, 3).");
    o.step = r.step() == 0.0f ? 0.5f : r.step();
    o.ertThreshold = r.ert_threshold() == 0.0f ? 0.99f : r.ert_threshold();
    o.skip = !r.no_skip();
    o.shade = r.shade();
    o.preintegrate = r.preintegrate();
    o.jitter = r.jitter();
    o.float64 = r.float64();
    if (r.clip_planes_size() > kMaxClipPlanes)
        return invalid("At most " + std::to_string(kMaxClipPlanes) + " clip planes; the request has " +
                       std::to_string(r.clip_planes_size()) + ".");
    for (const auto& p : r.clip_planes()) o.clipPlanes.emplace_back(p.a(), p.b(), p.c(), p.d());
    try {
        validateRenderOptions(o);
    } catch (const std::invalid_argument& e) {
        return invalid(e.what());
    }
    return o;
}

std::variant<SegmentOrder, Invalid> toSegmentOrder(const v1::Render& r, const std::vector<SegmentStats>* segments) {
    SegmentOrder out;
    if (r.hidden_labels_size() == 0 && r.segment_tfs_size() == 0) return out;
    // Bounded before anything is sorted or searched: a 1 MiB body holds 250 000 labels.
    if (r.hidden_labels_size() > net::kMaxSegmentEntries || r.segment_tfs_size() > net::kMaxSegmentEntries)
        return invalid("At most " + std::to_string(net::kMaxSegmentEntries) +
                       " hidden labels and as many segment TFs (one per label); the request has " +
                       std::to_string(r.hidden_labels_size()) + " and " + std::to_string(r.segment_tfs_size()) + ".");
    if (r.mode() != v1::MODE_COMPOSITE)
        return invalid("Hidden labels and segment TFs apply to MODE_COMPOSITE only.");
    if (!segments)
        return invalid("Series '" + r.series_id().substr(0, 80) +
                       "' has no label map: it takes no hidden labels or segment TFs.");
    auto check = [&](std::uint32_t label, const char* field) -> std::optional<Invalid> {
        const bool present = label == 0 || std::any_of(segments->begin(), segments->end(), [&](const SegmentStats& s) {
                                 return std::uint32_t(s.label) == label;
                             });
        if (!present)
            return invalid(std::string(field) + ": label " + std::to_string(label) +
                           " is not in the series' label map (VolumeInfo.segments lists its labels; 0 is the background).");
        return std::nullopt;
    };
    for (const std::uint32_t label : r.hidden_labels()) {
        if (auto bad = check(label, "hidden_labels")) return *bad;
        out.hiddenLabels.push_back(int(label));
    }
    for (const auto& s : r.segment_tfs()) {
        if (auto bad = check(s.label(), "segment_tfs")) return *bad;
        out.tfIds.emplace_back(int(s.label()), s.tf_id());
    }
    std::sort(out.hiddenLabels.begin(), out.hiddenLabels.end());
    std::sort(out.tfIds.begin(), out.tfIds.end());
    const auto twice = std::adjacent_find(out.hiddenLabels.begin(), out.hiddenLabels.end());
    if (twice != out.hiddenLabels.end())
        return invalid("hidden_labels lists label " + std::to_string(*twice) + " twice.");
    const auto twoTfs = std::adjacent_find(out.tfIds.begin(), out.tfIds.end(),
                                           [](const auto& a, const auto& b) { return a.first == b.first; });
    if (twoTfs != out.tfIds.end())
        return invalid("segment_tfs gives label " + std::to_string(twoTfs->first) + " two transfer functions.");
    return out;
}

std::variant<NavigateOrder, Invalid> toNavigateOrder(const v1::Navigate& n, const RenderLimits& limits) {
    if (auto bad = checkImageSize(n.width(), n.height(), limits)) return *bad;
    if (n.label() == 0)
        return invalid("Navigate: label 0 is the background, no segment to navigate to (VolumeInfo.segments lists them).");
    return NavigateOrder{n.series_id(), int(n.label()), int(n.width()), int(n.height())};
}

std::variant<SegmentStats, Invalid> navigationTarget(const NavigateOrder& order,
                                                     const std::vector<SegmentStats>* segments) {
    if (!segments)
        return invalid("Series '" + order.seriesId.substr(0, 80) +
                       "' has no label map: it has no segments to navigate to.");
    for (const SegmentStats& s : *segments)
        if (s.label == order.label) return s;
    std::string labels;
    for (std::size_t i = 0; i < segments->size() && i < 40; ++i)
        labels += (labels.empty() ? "" : ", ") + std::to_string((*segments)[i].label);
    if (segments->size() > 40) labels += ", …";
    return invalid("Navigate: label " + std::to_string(order.label) + " is not in the series' label map (it holds " +
                   labels + ").");
}

std::optional<Invalid> checkSegmentTfUnits(
    const TransferFunction& frameTf,
    const std::vector<std::pair<int, std::shared_ptr<const TransferFunction>>>& segmentTfs) {
    for (const auto& [label, tf] : segmentTfs)
        if (tf->unitDistance() != frameTf.unitDistance())
            return invalid("The TF of label " + std::to_string(label) + " has unit_distance " +
                           std::to_string(tf->unitDistance()) + " mm, the frame's TF " +
                           std::to_string(frameTf.unitDistance()) + " mm: segment TFs must share the frame's.");
    return std::nullopt;
}

std::variant<TransferFunction, Invalid> toTransferFunction(const v1::SetTransferFunction& s) {
    if (s.points_size() < 1 || s.points_size() > net::kMaxTfPoints)
        return invalid("A transfer function has 1 … " + std::to_string(net::kMaxTfPoints) +
                       " points; this one has " + std::to_string(s.points_size()) + ".");
    if (s.name().size() > 256) return invalid("The transfer function's name is longer than 256 bytes.");
    std::vector<TfPoint> pts;
    pts.reserve(std::size_t(s.points_size()));
    for (const auto& p : s.points()) pts.push_back(TfPoint{p.x(), p.a(), p.r(), p.g(), p.b()});
    const double unit = s.unit_distance() == 0.0 ? 1.0 : s.unit_distance();
    try {
        return TransferFunction(std::move(pts), unit, s.name());
    } catch (const std::invalid_argument& e) {
        return invalid(std::string("Bad transfer function: ") + e.what());
    }
}

}  // namespace vx::server
