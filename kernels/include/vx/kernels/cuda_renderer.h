#pragma once
/// @file cuda_renderer.h
/// The CUDA backend (DESIGN.md §4, TR §3–§5.5): the shared renderPixel run one thread per pixel on
/// one GPU, the volume resident in device memory (a linear copy for the exact software sampler, a
/// 3D texture for the hardware trilinear sampler). Host-only API; builds without nvcc, and in a
/// build without CUDA its constructor throws.
///
/// Frame preparation: the geometry is the CPU backend's (prepareFrameGeometry); the min/max
/// pyramid is built on the GPU at upload and the TF tables and brick classification by kernels
/// after a TF edit, with the CPU backend's values (the same 1D table and classification, the
/// pre-integrated table within float rounding), so both backends render from matching
/// FrameParams; only the arithmetic and, with the hardware sampler, the interpolation differ.
/// A renderer keeps the tables of up to 2 · kMaxTfsPerBatch TFs (least recently used out), so the
/// frames of one launch may each have their own TF and TFs used in turn are not rebuilt.
///
/// Each renderer launches on its own non-blocking CUDA stream: the launches of several renderers
/// (series) on one GPU run side by side (submitBatch … finishBatch).

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "vx/kernels/cpu_renderer.h"

namespace vx {

/// Software: the shared exact trilinear sampler (parity with the CPU within float rounding).
/// Hardware: the texture unit's trilinear filter (8-bit fractional weights; faster; its error is
/// measured by the parity test and the benchmark, never hidden).
enum class GpuSampler { Software, Hardware };

/// The times of a frame or a batch; every frame of a batch must share the kernel configuration
/// (mode, pre-integration, shading, precision).
struct GpuFrameTimes {
    double kernelMs = 0.0;  ///< CUDA events around the render launch(es)
    double totalMs = 0.0;   ///< request to image in host memory: preparation, uploads, launch, read-back
    /// CUDA events around the breadth-first skip passes; 0 where they are no kernels of their own
    /// (the fused scheme, GpuSkipPasses::InIntegration) or are not timed (dependent launches).
    double skipPassMs = 0.0;
    /// Wall time of the frame preparation before the launch (summed over a batch's frames): the
    /// geometry, and after a TF edit (or a change of table size, theta or brick sizes) the
    /// device's table builds and brick classification, synchronised. The TF-edit cost.
    double prepareMs = 0.0;
    /// CUDA events around the read-back of the output into pinned host memory, after the launch
    /// (0 with GpuReadBack::Mapped: the kernels wrote it there).
    double readBackMs = 0.0;
    /// Wall time of copying the images out of the pinned buffer into the caller's (0 in place).
    double copyOutMs = 0.0;
};

/// Empty-space skipping on the GPU. Fused: each ray tightens its interval on the coarse levels and
/// walks the finest level's bricks while integrating (one kernel). BreadthFirst (TR §4.2): one
/// kernel per pyramid level tightens every ray's [λ_near, λ_far], then the integration kernel
/// samples the tightened intervals without further skipping. Runs: the TR's kernels on the coarse
/// levels, then one that walks the finest level as the fused walk does, without sampling, and keeps
/// up to 4 runs of samples a ray (the gaps of transparent bricks between them left out); the
/// integration kernel samples the runs — the fused walk's samples (breadth_first.h). All take
/// the samples that skipping off takes, up to the skip budget (skip.h); the benchmark measures
/// which is faster.
enum class GpuSkipScheme { Fused, BreadthFirst, Runs };

/// How the breadth-first (and runs) scheme's skip passes run. PerLevel (TR §4.2): a kernel a
/// pyramid level over every ray, then the integration kernel. OneKernel: one kernel, each thread
/// taking its ray through every level in turn (breadth_first.h, skipPasses): a launch and a ray
/// set-up a level fewer, no interval written and read back between levels. InIntegration: no
/// skip kernel; each ray's first thread in the integration kernel runs skipPasses into the block's
/// shared memory and the ray's pieces integrate from there: no barrier between the passes and the
/// integration of a frame, and no runs in global memory (GpuFrameTimes::skipPassMs is then 0:
/// the passes are no kernel of their own).
enum class GpuSkipPasses { PerLevel, OneKernel, InIntegration };

/// Where shading's gradient comes from with the hardware sampler: six texture taps per sample
/// (central differences on the fly), or one fetch from a precomputed gradient volume (the per-voxel
/// central differences, interpolated by the texture unit: the same gradient, since trilinear
/// interpolation commutes with a one-voxel shift; 8 bytes per voxel more device memory).
enum class GpuGradient { OnTheFly, Volume };

/// The order in which a launch's blocks take the image's 8 × 8 tiles: row by row, centre first
/// (the longest rays of a centred volume start first; the cheap border tiles fill the tail of a
/// single frame), or cost first: each frame's tiles by the samples its skip passes left them, most
/// first (the longest processing time first: a lone frame's few heavy tiles no longer end it
/// alone). Cost first needs the passes in a kernel of their own (GpuSkipPasses::OneKernel, the
/// default for rays in pieces); elsewhere its frames go row by row. Packed rays: cost first, but
/// the integration kernel's threads take only the rays with samples, packed tile by tile in the
/// tiles' cost order, and write the other rays' pixels on the way (most of a lone frame's rays
/// miss the body), so no warp is spent on a ray with nothing to integrate; it needs
/// GpuSkipPasses::OneKernel too, and measured within ±4 % of cost first (BENCHMARKS.md, twentieth
/// session). The image and the sample counts are the same in every order.
enum class GpuTileOrder { RowMajor, CentreFirst, CostFirst, PackedRays };

/// How many threads a block of the ray kernels holds: a whole 8 × 8 tile (with pieces of rays,
/// 8 × 8 × pieces threads), or one warp (a quarter, half or eighth of the tile). An SM frees a
/// block's slot only when its last warp ends, so in a lone frame — where most warps end at once
/// (rays that miss) and a few run long — tile blocks hold idle slots beside their long warps;
/// warp blocks free each slot as its warp ends. The image is the same either way.
enum class GpuBlockShape { Tile, Warp };

/// How a launch's images reach host memory. Copy: the kernels write the device's output buffer,
/// read back into pinned host memory after the last kernel. Mapped: the kernels write each pixel
/// straight into that pinned memory, mapped into the device's address space, so the image crosses
/// PCIe while the rays still run and no read-back waits for the launch (and the launch needs no
/// device output buffer). The images are the same either way.
enum class GpuReadBack { Copy, Mapped };

/// How the hardware sampler's texture copies of the TF tables (1D and pre-integrated) hold their
/// entries: float4, or half floats (rounded to 11 significant bits; the texture unit fetches the
/// 2D table 2.5–3.9× faster so). The software sampler reads the float tables either way.
enum class GpuTablePrecision { Float, Half };

/// A finished batch's RGBA8 images where the renderer keeps them, in its pinned host memory, frame
/// after frame: valid until this renderer's next submitBatch, renderBatch or render.
struct GpuBatchImages {
    const std::uint8_t* data = nullptr;
    std::size_t frames = 0;
    std::size_t bytesPerFrame = 0;
    const std::uint8_t* frame(std::size_t i) const { return data + i * bytesPerFrame; }
};

/// The samples a round CudaRenderer::setPieceRound takes: 0 (no rounds) … 4096.
inline bool validPieceRound(int samples) { return samples >= 0 && samples <= 4096; }

/// The pieces per ray CudaRenderer::setRaySegments takes: 1, 2, 4, 8, or 0 (by the launch, raySegmentsFor).
inline bool validRaySegments(int segments) {
    return segments == 0 || segments == 1 || segments == 2 || segments == 4 || segments == 8;
}

/// A ray through `tf`'s most opaque value over volume values [lo, hi] reaches the early-termination
/// threshold within this many millimetres for endsRaysSoon (at ERT 0.99: α ≥ 0.44 per mm).
inline constexpr double kEndsRaysWithinMm = 8.0;

/// Whether rays through `tf` tend to end by early termination (threshold `ert`; 1: off) within a
/// few millimetres of what they first make visible — bone, skin — rather than cross the volume
/// translucent: its most opaque value over [lo, hi] reaches `ert` within kEndsRaysWithinMm.
inline bool endsRaysSoon(const TransferFunction& tf, double lo, double hi, float ert) {
    if (!(ert < 1.0f)) return false;
    const double a = tf.maxOpacity(lo, hi);
    if (!(a > 0.0)) return false;
    if (!(a < 1.0)) return true;
    return tf.unitDistance() * std::log(1.0 - double(ert)) / std::log(1.0 - a) <= kEndsRaysWithinMm;
}

/// Pieces per ray of the breadth-first integration pass that setRaySegments(0) gives a launch of
/// `rays` rays (frames × pixels), `endsSoon` when any of its frames' TFs endsRaysSoon. Up to one
/// 512² frame's 256 Ki rays leave the SMs idle behind the longest rays: 4 pieces where rays end
/// soon (the pieces behind a terminated one stop, FrameParams::pieceRound), 8 where they stay
/// translucent (measured on the H100, fifteenth session: Internal and Muscle 9 % faster in 8
/// than in 4, Bones the same, Native 10 % slower); up to 768 Ki, 2; more (four 512² frames,
/// one 1024² frame) fill the card with whole rays (one 1024² frame: 10–22 % faster than 4 pieces).
inline int raySegmentsFor(std::int64_t rays, bool endsSoon) {
    constexpr std::int64_t kLoneFrame = std::int64_t(512) * 512;
    if (rays <= kLoneFrame) return endsSoon ? 4 : 8;
    return rays <= 3 * kLoneFrame ? 2 : 1;
}

/// setSampleBatching(std::nullopt)'s choice for a frame: batches where they were measured to pay
/// (on the H100, sixteenth session), the hardware sampler's rays without a brick walk in their
/// sampling loop — breadth-first and runs integration (2–9 % faster than one sample at a time on
/// every preset, one frame or many), frames without skipping (11–20 %); one at a time for the
/// hardware sampler's fused walk (`fusedWalk`: the fused scheme with skipping on; batches cost
/// 4–10 % there) and for the software sampler (its eight loads a sample, twice in flight, cost
/// 3–40 %).
inline SampleBatching sampleBatchingFor(GpuSampler sampler, bool fusedWalk) {
    return sampler == GpuSampler::Hardware && !fusedWalk ? SampleBatching::Batched : SampleBatching::Single;
}

/// How a launch's skip passes run when none is chosen (CudaRenderer::setSkipPasses(std::nullopt)):
/// measured on the H100 (seventeenth session, the server's frames), the integration kernel runs
/// them where rays are whole (`segments` 1: a 1024² frame 5–7 % faster than the TR's kernel a
/// level, 8 and 32 frames a launch 4–12 %), one kernel where rays are in pieces (a lone 512² frame
/// 1–4 % faster than a kernel a level; in the integration kernel it is 9–16 % slower, the ray's
/// other pieces waiting while its first lane runs the passes).
inline GpuSkipPasses skipPassesFor(int segments) {
    return segments > 1 ? GpuSkipPasses::OneKernel : GpuSkipPasses::InIntegration;
}

class CudaRenderer {
public:
    /// Uploads `volume` to GPU `device`. The volume must outlive the renderer. Throws
    /// vx::CudaError (or std::runtime_error without CUDA) on failure.
    explicit CudaRenderer(const Volume& volume, int device = 0);
    ~CudaRenderer();
    CudaRenderer(const CudaRenderer&) = delete;
    CudaRenderer& operator=(const CudaRenderer&) = delete;

    /// One frame as pre-multiplied float RGBA (W·H·4, row 0 at the top), as CpuRenderer::render.
    void render(const RenderOptions& options, const TransferFunction& tf, std::vector<float>& rgba,
                GpuSampler sampler = GpuSampler::Software, GpuFrameTimes* times = nullptr,
                RenderStats* stats = nullptr);

    /// Several frames in one launch (a single 512² frame does not fill a large GPU). Output is
    /// RGBA8 pre-multiplied (what the server encodes), one vector per frame.
    void renderBatch(const std::vector<RenderOptions>& frames, const TransferFunction& tf,
                     std::vector<std::vector<std::uint8_t>>& rgba8, GpuSampler sampler,
                     GpuFrameTimes* times = nullptr);

    /// The most transfer functions the frames of one batch may have between them (the renderer
    /// keeps the tables of twice as many, least recently used out).
    static constexpr std::size_t kMaxTfsPerBatch = 4;

    /// renderBatch in two halves: submitBatch prepares the frames and enqueues their launch and
    /// read-back on this renderer's own stream, then returns; finishBatch waits for them and
    /// copies the images out (times->totalMs: submit to images). Between the two the renderer
    /// takes no other frame (std::logic_error), but other renderers on the same GPU do, and their
    /// batches run beside this one (a server renders several series' frames at once this way).
    /// `tfs`: one transfer function for every frame, or one per frame (at most kMaxTfsPerBatch
    /// different ones, and one over a label volume; else std::invalid_argument). A submitBatch
    /// that throws leaves nothing to finish.
    void submitBatch(const std::vector<RenderOptions>& frames, const std::vector<const TransferFunction*>& tfs,
                     GpuSampler sampler);
    void finishBatch(std::vector<std::vector<std::uint8_t>>& rgba8, GpuFrameTimes* times = nullptr);
    /// finishBatch without the copy: the images stay in the renderer's pinned memory (GpuBatchImages),
    /// for a caller that reads them before it asks for another frame (times->copyOutMs is 0).
    GpuBatchImages finishBatchInPlace(GpuFrameTimes* times = nullptr);

    /// Fills the device output with all-ones bytes (NaN floats, 255 bytes) before each launch, so a
    /// pixel the kernel failed to write shows (tests; costs a memset per frame).
    void setPoisonOutput(bool on);

    /// Chooses how later frames' images reach host memory (default Mapped: the kernels' time is
    /// the same either way, and the read-back after them is gone; BENCHMARKS.md, fourteenth session).
    void setReadBack(GpuReadBack readBack);
    /// Chooses the skipping scheme for later frames (default Fused).
    void setSkipScheme(GpuSkipScheme scheme);
    /// Chooses the gradient source of the hardware sampler (default OnTheFly); Volume builds the
    /// gradient volume on the device at the first shaded frame that needs it.
    void setGradient(GpuGradient gradient);
    /// Chooses the tile order for later frames (default CostFirst).
    void setTileOrder(GpuTileOrder order);
    /// Chooses how rays evaluate their composite samples for later frames (frame_params.h,
    /// SampleBatching); std::nullopt, the default: by the frame's sampler and walk
    /// (sampleBatchingFor).
    void setSampleBatching(std::optional<SampleBatching> batching);
    /// Chooses the ray kernels' block shape for later frames (default Tile).
    void setBlockShape(GpuBlockShape shape);
    /// Cuts each ray of the breadth-first (and runs) integration pass into this many pieces (1, 2, 4 or 8),
    /// integrated by neighbouring threads and composited front to back at the end, so that a lone
    /// frame's longest rays take a fraction of the time; 0: by the launch (raySegmentsFor: its
    /// rays, and whether its TFs end rays soon). Default 1. With early
    /// ray termination on, a piece behind an opaque front integrates until it stops (below): the
    /// image moves by at most 1 − ert per channel (breadth_first.h, RunPiece). The fused walk
    /// ignores it.
    void setRaySegments(int segments);
    /// The samples a piece of a ray integrates between looks at the pieces in front of it, each
    /// stopping once one in front has terminated (FrameParams::pieceRound; default 32); 0: each
    /// piece runs to its own end. 0 … 4096 (validPieceRound), else std::invalid_argument.
    void setPieceRound(int samples);
    /// Lets each breadth-first kernel after a frame's first start while the one before it ends
    /// (Hopper's programmatic dependent launch): its blocks are placed, and the launch's latency
    /// hidden, behind the previous pass's last blocks; each waits for that pass before reading
    /// what it wrote, so the images are the same. GpuFrameTimes::skipPassMs is then not measured
    /// (0): an event between the passes would keep them apart. Default off.
    void setDependentLaunch(bool on);
    /// Chooses how the breadth-first (and runs) scheme's skip passes are launched for later frames
    /// (GpuSkipPasses); std::nullopt, the default: by the launch's pieces (skipPassesFor). The
    /// same runs either way, so the same images.
    void setSkipPasses(std::optional<GpuSkipPasses> passes);
    /// Chooses the precision of the hardware sampler's TF table textures for later frames
    /// (default Float; Half is measured by the benchmark and bounded by the parity tests).
    void setTablePrecision(GpuTablePrecision precision);

    /// Sets the label volume for later composite frames, as CpuRenderer::setLabels: its segment
    /// indices go to the device as a linear copy (read nearest, 8 labels per sample, TfSegmented),
    /// the segments present per brick are found on the host once per pyramid; per frame the
    /// segment tables are built on the host (segments.h, the CPU backend's own) and copied over,
    /// and a toggle reclassifies the bricks on the host and copies their classes. Frames of one
    /// batch must share their segment settings.
    void setLabels(const Volume& labelMap);
    void clearLabels();

    /// Device memory this renderer holds, bytes.
    std::uint64_t deviceBytes() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vx
