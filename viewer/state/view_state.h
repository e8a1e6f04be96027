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
#include "vx/geometry/navigate.h"
#include "vx/net/client.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/segment_stats.h"
#include "vx/volume/volume.h"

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

/// TF ids of the viewer's frames: the frame's TF, then the segments' distinct TFs (kFirst…, +1, …).
inline constexpr std::uint32_t kFrameTfId = 1;
inline constexpr std::uint32_t kFirstSegmentTfId = 2;
/// The server stores 64 TFs per session (net::kMaxTfsPerSession); one is the frame's.
inline constexpr int kMaxSegmentTfs = 63;
/// How far the other labels fade while a segment is in focus (TR fig. 12), as `render --navigate`.
inline constexpr double kFocusFade = 0.15;

/// How one label of the label map is drawn (docs/SEGMENTS.md); label 0 is the background.
struct SegmentLook {
    int label = 0;
    std::string name;
    Vec3d colour{1, 1, 1};  ///< the server's (the label table's, else a fixed hue) or the user's
    bool visible = true;
    double opacity = 1.0;  ///< times the TF's opacity (and pre-multiplied colour), in [0, 1]
};

/// The open series' segments as the viewer shows them; empty for a series without a label map.
struct SegmentsState {
    std::vector<SegmentStats> stats;  ///< the server's, ascending by label (VolumeMeta::segments)
    std::vector<SegmentLook> looks;   ///< the background first, then one per entry of stats
    bool colourBySegment = false;     ///< each segment in its colour; else the TF's colours
    int focus = -1;                   ///< the segment navigated to (the others fade); -1: none
    bool empty() const { return stats.empty(); }
};

struct ViewState {
    VolumeGeometry volume;
    SegmentsState segments;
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

/// The request for one frame of this state. `tfId` 0 asks for the server's default TF. Composite
/// frames of a series with segments carry the hidden labels and the ids of segmentTfPlan's TFs;
/// the scalar modes ignore segments (the server refuses them there).
net::RenderRequest toRenderRequest(const ViewState& state, const FrameShape& shape, std::uint32_t tfId);

// ---- Segments (docs/SEGMENTS.md, TR §7) ------------------------------------------------------
// Every function that takes a label throws std::invalid_argument, with a sentence naming the
// series' labels, when the open series has no such segment (0, the background, always exists).

/// Every segment shown in the TF's colours, nothing in focus.
SegmentsState segmentsOf(const std::vector<SegmentStats>& stats);
SegmentLook& segmentLook(SegmentsState& segments, int label);
const SegmentLook& segmentLook(const SegmentsState& segments, int label);
void setSegmentVisible(SegmentsState& segments, int label, bool visible);
/// Only `label` shown: every other label hidden, the background too (as `render --show-only`),
/// so the segment stands alone; showing label 0 brings the background back.
void soloSegment(SegmentsState& segments, int label);
/// Every label shown, the background included, and nothing in focus.
void showAllSegments(SegmentsState& segments);
/// The hidden labels, ascending, as Render.hidden_labels takes them.
std::vector<std::uint32_t> hiddenLabels(const SegmentsState& segments);

/// The segment TFs of a frame: its distinct TFs (stored under kFirstSegmentTfId + i) and which
/// label takes which. A visible label gets one when its look differs from the frame TF's (an
/// opacity below 1, colourBySegment) or, with a focus, when it fades (navigate.h's
/// emphasiseSegment); the others, hidden ones included, take the frame TF and are not listed.
struct SegmentTfPlan {
    std::vector<TransferFunction> tfs;
    std::vector<net::SegmentTfId> labels;  ///< ascending by label
};
/// Throws std::invalid_argument past kMaxSegmentTfs distinct TFs.
SegmentTfPlan segmentTfPlan(const SegmentsState& segments, const TransferFunction& frameTf);

/// A label map on the series' grid painted from the segments' bounding boxes: the viewer has only
/// the statistics (the server keeps the label map). Larger boxes first, so the smaller ones inside
/// them stay, and `target`'s last and whole, so navigation's clip plane keeps all of its box.
Volume boxLabelMap(const VolumeGeometry& volume, const std::vector<SegmentStats>& stats,
                   int target);

/// A clip plane of volume index space (DESIGN.md §3) as the viewer's patient-space plane, its
/// origin the point of the plane nearest `near` (patient space); the inverse of planeInVolumeSpace.
ClipPlane clipPlaneFromVolumeSpace(const Vec4d& plane, const Mat4d& indexToPatient,
                                   const Vec3d& near);

// One-click navigation. A server of protocol 1.3 or later computes it (Navigate) on the series'
// real label map and CT: the viewer asks for it (RenderClient::navigate) and applies the answer
// (navigationFromServer, applyNavigation). Against an older server the viewer computes it itself
// on boxLabelMap (navigateTo), a coarser occlusion.

/// Whether the server of this HelloReply.minor navigates (Navigate, net::kNavigateMinor).
bool serverNavigates(int serverMinor);

/// The segment `label` of the open series that navigation may go to. Throws std::invalid_argument
/// with a sentence for no open series, label 0 (the background), a label the series lacks, and
/// statistics a server older than 1.2 did not send.
const SegmentStats& navigationTarget(const ViewState& state, int label);

/// The server's answer (Client::navigate) as navigate.h's Navigation: label, camera, P, clip
/// planes, azimuth and elevation, the chosen direction's occlusion (no candidate list).
Navigation navigationFromServer(const net::NavigationResult& result);

/// Applies a navigation to the state: its camera; the clip planes replaced by its planes (patient
/// space, each anchored near the segment's box centre); the segment shown and in focus, so the
/// others fade. Throws as navigationTarget for a label the series lacks.
void applyNavigation(ViewState& state, const Navigation& navigation);

/// One-click navigation computed here, for a server older than 1.3, to `label` for a width ×
/// height view (navigate.h's navigateToSegment on boxLabelMap, so other segments' boxes count as
/// occluders and unlabelled tissue does not), then applyNavigation. Returns what navigate.h chose.
Navigation navigateTo(ViewState& state, int label, int width, int height);

}  // namespace vx::viewer
