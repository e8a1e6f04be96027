#pragma once
/// @file navigate.h
/// One-click navigation to a segment (TR §7, fig. 12): a camera that frames the segment from the
/// least occluded of a fixed set of directions, a clip plane that cuts away what lies in front of
/// it, and an emphasis that keeps its TF while every other label fades. Host only.

#include <array>
#include <vector>

#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/segment_stats.h"
#include "vx/volume/volume.h"

namespace vx {

struct NavigationOptions {
    /// The image the camera is for (its aspect decides the framing).
    int width = 512, height = 512;
    /// The projected bounding box's larger extent as a share of the image side it runs along.
    double fill = 0.85;
    double viewAngleDeg = 30.0;  ///< as `--view` (DESIGN.md §3)
    /// Occlusion weights per mm of path from the segment toward the camera: voxels of other
    /// segments count 1; unlabelled voxels whose CT value is at least tissueHu count tissueWeight
    /// (body tissue, fat and bone; not air or lung). What the clip plane will cut counts cutWeight
    /// times as much as what stays between the plane and the segment.
    double tissueHu = -500.0;
    double tissueWeight = 0.25;
    double cutWeight = 0.25;
    /// At most this many voxels of the segment start occlusion rays (evenly strided).
    int maxRays = 1024;
};

/// One candidate direction and what it cost.
struct NavigationCandidate {
    Vec3d toCamera;          ///< unit, patient space (LPS), from the segment toward the camera
    double occlusion = 0.0;  ///< mean weighted occluder length per ray, mm
    double prior = 0.0;      ///< the radiologist's preference penalty (0: anterior)
    double cost = 0.0;       ///< (occlusion + 1 mm) · (1 + prior); lowest wins
};

struct Navigation {
    int label = 0;
    Vec3d toCamera;           ///< unit, patient space: from the focal point to the camera
    double azimuthDeg = 0.0;  ///< of toCamera in the `--view` convention (DESIGN.md §3)
    double elevationDeg = 0.0;
    CameraParams camera;            ///< perspective, looking at the centre of the segment's box
    Mat4d projection;               ///< P for options.width × options.height
    std::vector<Vec4d> clipPlanes;  ///< volume space; visible iff π·(p, 1) > 0
    NavigationCandidate chosen;
    std::vector<NavigationCandidate> candidates;  ///< every direction tried, in candidate order
};

/// The directions tried (unit, patient space, toward the camera): azimuth every 30° at elevations
/// −60°, −30°, 0°, 30° and 60°, and the two poles; 62 in all, anterior first.
std::vector<Vec3d> navigationDirections();

/// The radiologist's preference for a direction: 0 from anterior, 0.25 lateral, 0.5 posterior,
/// 1 from superior or inferior (views along the body axis are the least familiar).
double navigationPrior(const Vec3d& toCamera);

/// Navigates to `target` (an entry of segmentStatistics(labelMap)): tries every direction of
/// navigationDirections(), measures its occlusion on the label map (and on `ct`, on the same grid,
/// when given, for unlabelled tissue) along rays from the segment's voxels to that direction's
/// camera, and keeps the cheapest. Throws std::invalid_argument for a label map that is not
/// uint8/uint16, a CT on another grid, an empty segment or bad options.
Navigation navigateToSegment(const Volume& labelMap, const SegmentStats& target,
                             const NavigationOptions& options = {}, const Volume* ct = nullptr);

/// The same for one given direction (unit or not; patient space, toward the camera).
Navigation navigateFromDirection(const Volume& labelMap, const SegmentStats& target,
                                 const Vec3d& toCamera, const NavigationOptions& options = {},
                                 const Volume* ct = nullptr);

/// A label's own transfer function (the common-side twin of the kernels' SegmentTf).
struct LabelTf {
    int label = 0;
    TransferFunction tf;
};

/// Fig. 12's emphasis, as per-label TFs for RenderOptions::segmentTfs: `target` keeps its TF (its
/// entry in `own`, else `frameTf`); every other label of `labels` (the background 0 included)
/// gets its TF with opacity scaled by `fade` (withOpacityScaled). Labels in `hidden` are left out
/// (they stay hidden). All results share frameTf's unitDistance when `own` does.
std::vector<LabelTf> emphasiseSegment(int target, const std::vector<int>& labels,
                                      const TransferFunction& frameTf,
                                      const std::vector<LabelTf>& own = {}, double fade = 0.15,
                                      const std::vector<int>& hidden = {});

}  // namespace vx
