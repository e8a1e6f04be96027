#pragma once
/// @file cpu_renderer.h
/// The CPU backend (DESIGN.md §4): a thread pool over tiles of pixels calling the shared
/// renderPixel. The reference renderer, the fallback without a GPU, and what CI renders. Host only.

#include <cstdint>
#include <memory>
#include <vector>

#include "vx/core/math.h"
#include "vx/geometry/clip.h"
#include "vx/kernels/frame_params.h"
#include "vx/kernels/segments.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx {

/// Everything one frame needs besides the volume and the transfer function.
struct RenderOptions {
    /// P: volume index space → image space (DESIGN.md §3; see camera.h for builders).
    Mat4d projection = Mat4d::identity();
    int width = 0, height = 0;  ///< pixels, each in [1, kMaxImageSide]
    IntegrationMode mode = IntegrationMode::Composite;
    float step = 0.5f;              ///< Δ, voxel (index) units along the ray, > 0
    float ertThreshold = 0.99f;     ///< early ray termination at this α, in (0, 1]; 1 = off
    bool skip = true;               ///< empty-space skipping (never changes the image beyond 1/255)
    bool shade = false;             ///< Blinn–Phong headlight (composite only)
    bool preintegrate = false;      ///< pre-integrated TF (composite only)
    bool jitter = false;            ///< jitter ray starts from the 64 × 64 jitter table
    std::vector<Vec4d> clipPlanes;  ///< volume space, visible iff π·(p, 1) > 0; ≤ kMaxClipPlanes
    bool float64 = false;           ///< double arithmetic throughout (the reference path)
    /// CPU, shaded float32 frames of int16 volumes: central differences from a gradient volume
    /// (8 bytes a voxel, built on the first such frame and kept; kernels/cpu/gradient_volume.h)
    /// instead of from the voxels at each sample. The same gradient up to float rounding.
    bool gradientVolume = true;
    /// Composite: samples whose values lie where the TF's α is 0 (pre-integrated: segments with
    /// both values there) are classified transparent without reading the tables, whose entries
    /// there are exactly 0 (FrameParams::transparentBelow). The same image to the bit; off for
    /// benchmarks and the tests that show it.
    bool cullTransparentValues = true;
    /// Brick edge lengths of the skip pyramid, voxels, fine to coarse (TR §4.2: 8 and 64).
    std::vector<int> brickSizes = {8, 64};
    /// A brick is transparent when the TF's maximum α over its value range is below theta.
    float theta = 0.002f;
    int lut1DSize = 4096;  ///< entries of the 1D table over the TF ∪ volume value range
    int lut2DSize = 512;   ///< entries per axis of the pre-integrated table
    /// Segments (composite only, with a label volume set on the renderer; docs/SEGMENTS.md): the
    /// label values hidden (they count as empty, for skipping too), and TFs of their own for some
    /// labels; every other label, label 0 (the background) included, takes the frame's TF. Each
    /// must name a label the label volume holds.
    std::vector<int> hiddenLabels;
    std::vector<SegmentTf> segmentTfs;
};

/// Largest accepted image side and pixel count (a 16k² float RGBA frame is already 4 GiB).
inline constexpr int kMaxImageSide = 16384;
inline constexpr std::int64_t kMaxImagePixels = std::int64_t(1) << 26;

struct RenderStats {
    std::uint64_t samplesTaken = 0;    ///< volume samples evaluated (gradient taps not counted)
    /// Composite samples of source α > 0 (CpuRenderer only; 0 from the CUDA backend, which takes
    /// the same samples): samplesTaken ÷ samplesVisible is what skipping still fetches in vain.
    std::uint64_t samplesVisible = 0;
    std::uint64_t samplesSkipped = 0;  ///< samples of the clipped rays that skipping left out
    double milliseconds = 0.0;         ///< wall time of render(), tables included
};

/// Renders one volume on the CPU. The pyramid of min/max bricks is built at construction; a TF
/// change only reclassifies bricks. The volume must outlive the renderer. render() is not
/// re-entrant (one device thread drives one renderer), but its result does not depend on the thread
/// count.
class CpuRenderer {
public:
    /// `threads` ≤ 0 means all hardware threads. Supports every ScalarType.
    explicit CpuRenderer(const Volume& volume, int threads = 0);
    ~CpuRenderer();
    CpuRenderer(const CpuRenderer&) = delete;
    CpuRenderer& operator=(const CpuRenderer&) = delete;

    /// Renders into `rgbaPremultiplied` (resized to W·H·4 floats, row 0 at the top, x fastest).
    /// Throws std::invalid_argument with a clear sentence for invalid options: a non-finite,
    /// singular or ill-conditioned P; sizes ≤ 0 or above the limits; step ≤ 0 or not finite; an
    /// ERT threshold outside (0, 1]; more than kMaxClipPlanes planes or non-finite ones; bad brick
    /// sizes, theta or table sizes.
    void render(const RenderOptions& options, const TransferFunction& tf,
                std::vector<float>& rgbaPremultiplied, RenderStats* stats = nullptr);

    /// The FrameParams that render() uses for these options (validated as render() does; tables
    /// and brick classes built or taken from the cache). Its pointers reference this renderer's
    /// host tables and stay valid until the next prepareFrame() or render(). For parity tests of
    /// other backends, which copy the tables to their own memory.
    FrameParams prepareFrame(const RenderOptions& options, const TransferFunction& tf);

    int threadCount() const;

    /// Sets the label volume (uint8 or uint16 on the volume's grid: the same dims; loadLabelMap
    /// checks the geometry) that composite frames are classified by from now on (TfSegmented,
    /// RenderOptions::hiddenLabels and segmentTfs). The segments present per brick are found once
    /// here; hiding a segment later only reclassifies bricks. Throws std::invalid_argument for
    /// other dims, another voxel type or more than kMaxSegments − 1 labels.
    void setLabels(const Volume& labelMap);
    /// Back to frames without segments.
    void clearLabels();
    bool hasLabels() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

/// Checks `options` as render() does; throws std::invalid_argument on the first problem.
void validateRenderOptions(const RenderOptions& options);

/// The geometry part of the FrameParams that CpuRenderer::prepareFrame() returns for `volume` and
/// these options: validation (as render()), P⁻¹, IndexToPatient and the gradient matrix, image and
/// volume sizes, the mode and its flags, step, ERT, clip planes and the jitter table (a static
/// host table, valid for the program's lifetime). No TF tables and no pyramid: tf1d, tf2d and
/// skipLevels stay empty and numSkipLevels 0, for the caller to fill (prepareFrame() from its
/// host tables; the CUDA backend with tables it builds on the device). Throws
/// std::invalid_argument as render() does, and for an empty volume or a singular IndexToPatient.
FrameParams prepareFrameGeometry(const Volume& volume, const RenderOptions& options);

/// Sets fp.transparentBelow / transparentAbove for `tf` once fp's tables are in (tf1d, and tf2d
/// when pre-integrating; the values of any backend's tables of `tf` over the same ranges): the
/// TF's zero-opacity bounds (TransferFunction::zeroOpacityBounds), each moved two entries of the
/// coarser table further into its zero range, so that every entry a lookup there interpolates
/// (±1 entry) lies where α is 0, and is therefore exactly 0 in the 1D table (α at the entry's
/// value) and in the pre-integrated one (prefix integrals that do not change there). Leaves them
/// at "none" with options.cullTransparentValues off, and for the scalar modes.
void setTransparentValues(FrameParams& fp, const TransferFunction& tf, const RenderOptions& options);

}  // namespace vx
