#include "view_state.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace vx::viewer {

namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

/// Rodrigues' rotation of v about the unit axis k by angle a (radians).
Vec3d rotateAbout(const Vec3d& v, const Vec3d& k, double a) {
    const double c = std::cos(a), s = std::sin(a);
    return v * c + cross(k, v) * s + k * (dot(k, v) * (1.0 - c));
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
    return q;
}

}  // namespace vx::viewer
