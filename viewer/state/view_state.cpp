#include "view_state.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "vx/net/protocol.h"

namespace vx::viewer {

namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

/// Rodrigues' rotation of v about the unit axis k by angle a (radians).
Vec3d rotateAbout(const Vec3d& v, const Vec3d& k, double a) {
    const double c = std::cos(a), s = std::sin(a);
    return v * c + cross(k, v) * s + k * (dot(k, v) * (1.0 - c));
}

/// "1–31" or "3, 7": the labels in runs, for an error message.
std::string labelRuns(const std::vector<SegmentStats>& stats) {
    std::string out;
    for (std::size_t i = 0; i < stats.size();) {
        std::size_t j = i;
        while (j + 1 < stats.size() && stats[j + 1].label == stats[j].label + 1) ++j;
        out += (out.empty() ? "" : ", ") + std::to_string(stats[i].label);
        if (j > i) out += (j == i + 1 ? ", " : "–") + std::to_string(stats[j].label);
        i = j + 1;
    }
    return out;
}

/// `tf` with every point in colour `rgb` (pre-multiplied: times its opacity), opacities kept.
TransferFunction withColour(const TransferFunction& tf, const Vec3d& rgb) {
    std::vector<TfPoint> points = tf.points();
    for (TfPoint& p : points) {
        p.r = std::clamp(rgb.x, 0.0, 1.0) * p.a;
        p.g = std::clamp(rgb.y, 0.0, 1.0) * p.a;
        p.b = std::clamp(rgb.z, 0.0, 1.0) * p.a;
    }
    return TransferFunction(std::move(points), tf.unitDistance(), tf.name());
}
}  // namespace

VolumeGeometry VolumeGeometry::fromMeta(const net::VolumeMeta& meta) {
    VolumeGeometry g;
    g.seriesId = meta.series.id;
    g.modality = meta.series.modality;
    g.dims = meta.series.dims;
    g.indexToPatient = meta.indexToPatient;
    g.valueMin = meta.valueMin;
    g.valueMax = meta.valueMax;
    return g;
}

std::array<Vec3d, 8> patientCorners(const VolumeGeometry& volume) {
    const Vec3d hi{double(volume.dims[0] - 1), double(volume.dims[1] - 1), double(volume.dims[2] - 1)};
    std::array<Vec3d, 8> corners;
    for (int c = 0; c < 8; ++c) {
        const Vec3d p{(c & 1) ? hi.x : 0.0, (c & 2) ? hi.y : 0.0, (c & 4) ? hi.z : 0.0};
        corners[std::size_t(c)] = transformPoint(volume.indexToPatient, p);
    }
    return corners;
}

std::array<double, 6> patientBounds(const VolumeGeometry& volume) {
    std::array<double, 6> b{};
    for (int axis = 0; axis < 3; ++axis) {
        b[std::size_t(2 * axis)] = std::numeric_limits<double>::infinity();
        b[std::size_t(2 * axis + 1)] = -std::numeric_limits<double>::infinity();
    }
    for (const Vec3d& p : patientCorners(volume))
        for (int axis = 0; axis < 3; ++axis) {
            b[std::size_t(2 * axis)] = std::min(b[std::size_t(2 * axis)], p[axis]);
            b[std::size_t(2 * axis + 1)] = std::max(b[std::size_t(2 * axis + 1)], p[axis]);
        }
    return b;
}

Vec3d patientCentre(const VolumeGeometry& volume) {
    const Vec3d hi{double(volume.dims[0] - 1), double(volume.dims[1] - 1), double(volume.dims[2] - 1)};
    return transformPoint(volume.indexToPatient, hi * 0.5);
}

double patientRadius(const VolumeGeometry& volume) {
    const Vec3d c = patientCentre(volume);
    double r = 0;
    for (const Vec3d& p : patientCorners(volume)) r = std::max(r, length(p - c));
    return r > 0 ? r : 1.0;
}

Vec4d planeInVolumeSpace(const ClipPlane& plane, const Mat4d& indexToPatient) {
    // n·(M p + t − o) = (Mᵀ n)·p + n·(t − o), with M the linear part and t the translation.
    const Vec3d n = plane.normal;
    const Vec3d t{indexToPatient.m[0][3], indexToPatient.m[1][3], indexToPatient.m[2][3]};
    Vec3d nIndex;
    for (int j = 0; j < 3; ++j)
        nIndex[j] = n.x * indexToPatient.m[0][j] + n.y * indexToPatient.m[1][j] + n.z * indexToPatient.m[2][j];
    return {nIndex, dot(n, t - plane.origin)};
}

ClipPlane quickPlane(QuickPlane axis, double fraction, const VolumeGeometry& volume) {
    if (!(fraction >= 0.0 && fraction <= 1.0))
        throw std::invalid_argument("a clip fraction must lie in [0, 1]");
    const auto b = patientBounds(volume);
    ClipPlane p;
    p.origin = patientCentre(volume);
    const int a = axis == QuickPlane::Sagittal ? 0 : (axis == QuickPlane::Coronal ? 1 : 2);
    p.origin[a] = b[std::size_t(2 * a)] + fraction * (b[std::size_t(2 * a + 1)] - b[std::size_t(2 * a)]);
    // LPS: left is +x, anterior is −y, superior is +z.
    switch (axis) {
        case QuickPlane::Sagittal: p.normal = {1, 0, 0}; break;
        case QuickPlane::Coronal: p.normal = {0, -1, 0}; break;
        case QuickPlane::Axial: p.normal = {0, 0, 1}; break;
    }
    return p;
}

QuickPlane parseQuickPlane(const std::string& name) {
    if (name == "axial") return QuickPlane::Axial;
    if (name == "coronal") return QuickPlane::Coronal;
    if (name == "sagittal") return QuickPlane::Sagittal;
    throw std::invalid_argument("unknown plane '" + name + "' (axial, coronal or sagittal)");
}

CameraParams namedViewCamera(const NamedView& view, const VolumeGeometry& volume, int width, int height) {
    return cameraForNamedView(view, volume.dims, volume.indexToPatient, width, height);
}

CameraParams rotateCamera(const CameraParams& camera, double dAzimuthDeg, double dElevationDeg) {
    CameraParams c = camera;
    const Vec3d superior{0, 0, 1};
    Vec3d toCamera = c.position - c.focalPoint;
    Vec3d up = rotateAbout(c.viewUp, superior, dAzimuthDeg * kDegToRad);
    toCamera = rotateAbout(toCamera, superior, dAzimuthDeg * kDegToRad);
    // Right axis of the turned camera; elevating turns toCamera toward up, i.e. about −right.
    const Vec3d right = normalize(cross(-toCamera, up));
    toCamera = rotateAbout(toCamera, right, -dElevationDeg * kDegToRad);
    up = rotateAbout(up, right, -dElevationDeg * kDegToRad);
    c.position = c.focalPoint + toCamera;
    c.viewUp = normalize(up);
    return c;
}

CameraParams withVolumeClippingRange(const CameraParams& camera, const VolumeGeometry& volume) {
    CameraParams c = camera;
    const Vec3d dir = normalize(c.focalPoint - c.position);
    double nearest = std::numeric_limits<double>::infinity(), farthest = 0;
    for (const Vec3d& p : patientCorners(volume)) {
        const double d = dot(p - c.position, dir);
        nearest = std::min(nearest, d);
        farthest = std::max(farthest, d);
    }
    const double radius = patientRadius(volume);
    c.clippingFar = std::max(farthest * 1.01, radius * 2e-3);
    c.clippingNear = std::max(nearest * 0.99, c.clippingFar * 1e-3);
    return c;
}

net::RenderRequest toRenderRequest(const ViewState& state, const FrameShape& shape, std::uint32_t tfId) {
    if (!state.volume.valid()) throw std::invalid_argument("no series is open");
    if (shape.width <= 0 || shape.height <= 0) throw std::invalid_argument("a frame needs a positive size");
    net::RenderRequest q;
    q.seriesId = state.volume.seriesId;
    const CameraParams cam = withVolumeClippingRange(state.camera, state.volume);
    q.projection = projectionFromCamera(cam, state.volume.indexToPatient, shape.width, shape.height);
    q.width = shape.width;
    q.height = shape.height;
    q.mode = state.mode;
    q.step = shape.step;
    const bool composite = state.mode == net::Mode::Composite;
    q.shade = composite && state.quality.shade;
    q.preintegrate = composite && state.quality.preintegrate;
    q.jitter = state.quality.jitter;
    for (const ClipPlane& p : state.clipPlanes)
        if (p.enabled) q.clipPlanes.push_back(planeInVolumeSpace(p, state.volume.indexToPatient));
    q.tfId = tfId;
    q.interactive = shape.interactive;
    // Interactive frames take the GPU's texture filter (8-bit weights, ≈ 1/100 at worst: below
    // what their JPEG loses), stills the exact software sampler; a CPU device ignores the choice.
    q.hardwareSampler = shape.interactive;
    q.codec = shape.interactive ? net::Codec::Jpeg : net::Codec::Png;
    q.quality = shape.interactive ? state.quality.jpegQuality : 0;
    if (composite && !state.segments.empty()) {
        q.hiddenLabels = hiddenLabels(state.segments);
        q.segmentTfs = segmentTfPlan(state.segments, state.tf).labels;
    }
    return q;
}

SegmentsState segmentsOf(const std::vector<SegmentStats>& stats) {
    SegmentsState s;
    if (stats.empty()) return s;
    s.stats = stats;
    s.looks.push_back(SegmentLook{0, "background", {0.6, 0.6, 0.6}});
    for (const SegmentStats& st : stats)
        s.looks.push_back(SegmentLook{st.label, st.name, st.colour});
    return s;
}

SegmentLook& segmentLook(SegmentsState& segments, int label) {
    return const_cast<SegmentLook&>(segmentLook(std::as_const(segments), label));
}

const SegmentLook& segmentLook(const SegmentsState& segments, int label) {
    if (segments.empty())
        throw std::invalid_argument("this series has no label map, so no segment " +
                                    std::to_string(label));
    for (const SegmentLook& l : segments.looks)
        if (l.label == label) return l;
    throw std::invalid_argument("this series has no segment " + std::to_string(label) +
                                " (its labels: " + labelRuns(segments.stats) +
                                "; 0 is the background)");
}

void setSegmentVisible(SegmentsState& segments, int label, bool visible) {
    segmentLook(segments, label).visible = visible;
}

void soloSegment(SegmentsState& segments, int label) {
    segmentLook(segments, label);  // an unknown label changes nothing
    for (SegmentLook& l : segments.looks) l.visible = l.label == label;
}

void showAllSegments(SegmentsState& segments) {
    for (SegmentLook& l : segments.looks) l.visible = true;
    segments.focus = -1;
}

std::vector<std::uint32_t> hiddenLabels(const SegmentsState& segments) {
    std::vector<std::uint32_t> out;
    for (const SegmentLook& l : segments.looks)
        if (!l.visible) out.push_back(std::uint32_t(l.label));
    return out;
}

SegmentTfPlan segmentTfPlan(const SegmentsState& segments, const TransferFunction& frameTf) {
    std::vector<LabelTf> own;
    std::vector<int> labels, hidden;
    for (const SegmentLook& l : segments.looks) {
        labels.push_back(l.label);
        if (!l.visible) {
            hidden.push_back(l.label);
            continue;
        }
        const bool recolour = segments.colourBySegment && l.label != 0;
        if (!recolour && l.opacity >= 1.0) continue;
        TransferFunction tf = recolour ? withColour(frameTf, l.colour) : frameTf;
        if (l.opacity < 1.0) tf = withOpacityScaled(tf, std::clamp(l.opacity, 0.0, 1.0));
        own.push_back({l.label, std::move(tf)});
    }
    const std::vector<LabelTf> perLabel =
        segments.focus >= 0
            ? emphasiseSegment(segments.focus, labels, frameTf, own, kFocusFade, hidden)
            : own;
    // Labels in ascending order (looks are), each TF stored once however many labels take it.
    SegmentTfPlan plan;
    for (const LabelTf& l : perLabel) {
        auto it = std::find(plan.tfs.begin(), plan.tfs.end(), l.tf);
        if (it == plan.tfs.end()) {
            if (int(plan.tfs.size()) >= kMaxSegmentTfs)
                throw std::invalid_argument("the server keeps at most " +
                                            std::to_string(kMaxSegmentTfs) +
                                            " segment transfer functions: colour fewer segments");
            plan.tfs.push_back(l.tf);
            it = plan.tfs.end() - 1;
        }
        plan.labels.push_back(net::SegmentTfId{
            std::uint32_t(l.label), kFirstSegmentTfId + std::uint32_t(it - plan.tfs.begin())});
    }
    return plan;
}

Volume boxLabelMap(const VolumeGeometry& volume, const std::vector<SegmentStats>& stats,
                   int target) {
    int maxLabel = 0;
    for (const SegmentStats& s : stats) maxLabel = std::max(maxLabel, s.label);
    Volume map(volume.dims, maxLabel > 255 ? ScalarType::UInt16 : ScalarType::UInt8);
    map.indexToPatient = volume.indexToPatient;
    map.spacing = {length(column3(volume.indexToPatient, 0)),
                   length(column3(volume.indexToPatient, 1)),
                   length(column3(volume.indexToPatient, 2))};
    auto boxVoxels = [](const SegmentStats& s) {
        double n = 1;
        for (std::size_t a = 0; a < 3; ++a) n *= double(s.boxMax[a] - s.boxMin[a] + 1);
        return n;
    };
    std::vector<const SegmentStats*> order;
    for (const SegmentStats& s : stats)
        if (s.label != target) order.push_back(&s);
    std::stable_sort(order.begin(), order.end(), [&](const SegmentStats* a, const SegmentStats* b) {
        return boxVoxels(*a) > boxVoxels(*b);
    });
    for (const SegmentStats& s : stats)
        if (s.label == target) order.push_back(&s);
    const auto& d = volume.dims;
    auto paint = [&](auto& voxels) {
        using T = typename std::decay_t<decltype(voxels)>::value_type;
        for (const SegmentStats* s : order) {
            std::array<int, 3> lo{}, hi{};
            for (std::size_t a = 0; a < 3; ++a) {
                lo[a] = std::max(0, s->boxMin[a]);
                hi[a] = std::min(d[a] - 1, s->boxMax[a]);
            }
            for (int z = lo[2]; z <= hi[2]; ++z)
                for (int y = lo[1]; y <= hi[1]; ++y)
                    for (int x = lo[0]; x <= hi[0]; ++x)
                        voxels[(std::size_t(z) * std::size_t(d[1]) + std::size_t(y)) *
                                   std::size_t(d[0]) +
                               std::size_t(x)] = T(s->label);
        }
    };
    if (map.type() == ScalarType::UInt16)
        paint(map.voxels<std::uint16_t>());
    else
        paint(map.voxels<std::uint8_t>());
    map.invalidateRange();
    return map;
}

ClipPlane clipPlaneFromVolumeSpace(const Vec4d& plane, const Mat4d& indexToPatient,
                                   const Vec3d& near) {
    Mat4d inv;
    if (!invert(indexToPatient, inv))
        throw std::invalid_argument("the series' IndexToPatient is singular");
    // π·(M⁻¹(p − t), 1) = (M⁻ᵀ n)·(p − t) + d: the patient normal is M⁻ᵀ n, made unit.
    const Vec3d ni = plane.xyz();
    Vec3d n;
    for (int j = 0; j < 3; ++j) n[j] = inv.m[0][j] * ni.x + inv.m[1][j] * ni.y + inv.m[2][j] * ni.z;
    const double len = length(n);
    if (!(len > 0)) throw std::invalid_argument("a clip plane needs a non-zero normal");
    const Vec3d unit = n / len;
    const double offset = (plane.w - dot(n, column3(indexToPatient, 3))) / len;  // u·p + offset
    ClipPlane out;
    out.normal = unit;
    out.origin = near - unit * (dot(unit, near) + offset);
    return out;
}

bool serverNavigates(int serverMinor) { return serverMinor >= int(net::kNavigateMinor); }

const SegmentStats& navigationTarget(const ViewState& state, int label) {
    if (!state.volume.valid()) throw std::invalid_argument("no series is open");
    if (label == 0)
        throw std::invalid_argument("the background (label 0) is no segment to navigate to");
    (void)segmentLook(state.segments, label);  // throws, naming the labels, for one the series lacks
    const SegmentStats& target =
        *std::find_if(state.segments.stats.begin(), state.segments.stats.end(),
                      [&](const SegmentStats& s) { return s.label == label; });
    if (target.voxels == 0)
        throw std::invalid_argument("the server sent no statistics for segment " +
                                    std::to_string(label) + " (a server older than 1.2)");
    return target;
}

Navigation navigationFromServer(const net::NavigationResult& result) {
    Navigation n;
    n.label = result.label;
    n.camera = result.camera;
    n.projection = result.projection;
    n.clipPlanes = result.clipPlanes;
    n.azimuthDeg = result.azimuthDeg;
    n.elevationDeg = result.elevationDeg;
    const Vec3d toCamera = result.camera.position - result.camera.focalPoint;
    const double len = length(toCamera);
    n.toCamera = len > 0 ? toCamera / len : Vec3d(0, -1, 0);
    n.chosen.toCamera = n.toCamera;
    n.chosen.occlusion = result.occlusionMm;
    return n;
}

void applyNavigation(ViewState& state, const Navigation& n) {
    const SegmentStats& target = navigationTarget(state, n.label);
    state.camera = n.camera;
    Vec3d centre;
    for (std::size_t a = 0; a < 3; ++a)
        centre[int(a)] = 0.5 * (target.boxMin[a] + target.boxMax[a]);
    centre = transformPoint(state.volume.indexToPatient, centre);
    state.clipPlanes.clear();
    for (const Vec4d& p : n.clipPlanes)
        state.clipPlanes.push_back(
            clipPlaneFromVolumeSpace(p, state.volume.indexToPatient, centre));
    segmentLook(state.segments, n.label).visible = true;
    state.segments.focus = n.label;
}

Navigation navigateTo(ViewState& state, int label, int width, int height) {
    const SegmentStats& target = navigationTarget(state, label);
    NavigationOptions options;
    options.width = width;
    options.height = height;
    const Navigation n = vx::navigateToSegment(
        boxLabelMap(state.volume, state.segments.stats, label), target, options);
    applyNavigation(state, n);
    return n;
}

}  // namespace vx::viewer
