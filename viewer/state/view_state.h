#pragma once
// ViewState: everything the viewer shows, as plain data (DESIGN.md §7 "state"; no Qt, no VTK), and
// its translation into the protocol's RenderRequest. The widgets edit a ViewState; the RenderClient
// sends what it says.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/net/client.h"
#include "vx/tf/transfer_function.h"

namespace vx::viewer {

/// The server takes at least 8 planes (DESIGN.md §3); the viewer offers exactly 8.
inline constexpr int kMaxClipPlanes = 8;

/// The opened series, as the server described it.
struct VolumeGeometry {
    std::string seriesId;
    std::string modality;
    std::array<int, 3> dims{0, 0, 0};
    Mat4d indexToPatient = Mat4d::identity();
    double valueMin = 0, valueMax = 0;

    static VolumeGeometry fromMeta(const net::VolumeMeta& meta);
    bool valid() const { return !seriesId.empty() && dims[0] > 0 && dims[1] > 0 && dims[2] > 0; }
};

/// A clip plane in patient space (LPS, mm): a point p is kept iff normal·(p − origin) > 0.
struct ClipPlane {
    Vec3d origin{0, 0, 0};
    Vec3d normal{0, 0, 1};
    bool enabled = true;
    bool operator==(const ClipPlane& o) const {
        return origin.x == o.origin.x && origin.y == o.origin.y && origin.z == o.origin.z && normal.x == o.normal.x &&
               normal.y == o.normal.y && normal.z == o.normal.z && enabled == o.enabled;
    }
};

/// Axis-aligned quick planes. Each keeps the part toward the patient's superior, anterior or left side.
enum class QuickPlane { Axial, Coronal, Sagittal };

/// Render-quality options of the still frame (interactive frames are chosen by InteractivePolicy).
struct QualityOptions {
    bool shade = true;
    bool preintegrate = false;
    bool jitter = false;
    float stillStep = 0.5f;  ///< voxels (DESIGN.md §3 default)
    int jpegQuality = 80;    ///< interactive frames, 1…100
};

struct ViewState {
    VolumeGeometry volume;
    CameraParams camera;
    std::vector<ClipPlane> clipPlanes;  ///< at most kMaxClipPlanes
    TransferFunction tf;
    std::uint64_t tfVersion = 0;  ///< bumped on every edit, so the client re-stores the TF only then
    net::Mode mode = net::Mode::Composite;
    QualityOptions quality;
};

/// How one frame is asked for: its pixel size and, for interactive frames, the reduced step.
struct FrameShape {
    int width = 0, height = 0;
    bool interactive = false;
    float step = 0.5f;
};

/// The eight corners of the volume's sampled box [0, w−1] × [0, h−1] × [0, d−1] in patient space.
std::array<Vec3d, 8> patientCorners(const VolumeGeometry& volume);
/// Axis-aligned patient-space bounds {xmin, xmax, ymin, ymax, zmin, zmax} of the box.
std::array<double, 6> patientBounds(const VolumeGeometry& volume);
Vec3d patientCentre(const VolumeGeometry& volume);
/// Half the diagonal of the box in patient space, mm.
double patientRadius(const VolumeGeometry& volume);

/// A plane as the 4-vector of DESIGN.md §3 in volume index space: π·(p_index, 1) > 0 keeps p.
Vec4d planeInVolumeSpace(const ClipPlane& plane, const Mat4d& indexToPatient);

/// The quick plane at `fraction` ∈ [0, 1] of the box's patient extent along the LPS axis (x: right →
/// left, y: anterior → posterior, z: inferior → superior), keeping the superior (axial), anterior
/// (coronal) or left (sagittal) part.
ClipPlane quickPlane(QuickPlane axis, double fraction, const VolumeGeometry& volume);
/// Parses "axial", "coronal", "sagittal". Throws std::invalid_argument otherwise.
QuickPlane parseQuickPlane(const std::string& name);

/// The named view of DESIGN.md §3 for this volume.
CameraParams namedViewCamera(const NamedView& view, const VolumeGeometry& volume, int width, int height);
/// Turns the camera about its focal point: DAZ about the patient's superior axis (toward the
/// patient's left, as AZ of a named view), then DEL about the camera's right axis (toward superior).
CameraParams rotateCamera(const CameraParams& camera, double dAzimuthDeg, double dElevationDeg);
/// The camera with near and far planes that enclose the volume's box (near stays positive when the
/// camera is inside it), so the server samples the whole visible volume.
CameraParams withVolumeClippingRange(const CameraParams& camera, const VolumeGeometry& volume);

/// The request for one frame of this state. `tfId` 0 asks for the server's default TF.
net::RenderRequest toRenderRequest(const ViewState& state, const FrameShape& shape, std::uint32_t tfId);

}  // namespace vx::viewer
