#include "vx/kernels/cpu_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>

#include "gradient_volume.h"
#include "skip_pyramid.h"
#include "vx/core/thread_pool.h"
#include "vx/kernels/dispatch.h"
#include "vx/kernels/march.h"
#include "vx/kernels/samplers.h"

namespace vx {

namespace {

constexpr int kTileSize = 16;    // pixels per tile side: small enough to balance 2–128 threads
constexpr int kJitterSize = 64;  // jitter table side
constexpr int kRangeBins = 256;  // max-opacity table bins (16 HU each over a CT range)

bool finiteMatrix(const Mat4d& m) {
    for (const auto& row : m.m)
        for (double v : row)
            if (!std::isfinite(v)) return false;
    return true;
}

// A fixed, seedless table so that jittered frames are reproducible (PCG-style integer hash).
std::vector<float> makeJitterTable() {
    std::vector<float> t(std::size_t(kJitterSize) * kJitterSize);
    for (std::size_t i = 0; i < t.size(); ++i) {
        std::uint32_t h = std::uint32_t(i) * 747796405u + 2891336453u;
        h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
        h = (h >> 22u) ^ h;
        t[i] = float(h >> 8) * (1.0f / 16777216.0f);  // 24 bits: strictly below 1
    }
    return t;
}

}  // namespace

void validateRenderOptions(const RenderOptions& o) {
    if (o.width <= 0 || o.height <= 0) {
        throw std::invalid_argument("The image width and height must both be positive.");
    }
    if (o.width > kMaxImageSide || o.height > kMaxImageSide ||
        std::int64_t(o.width) * o.height > kMaxImagePixels) {
        throw std::invalid_argument("The image is too large: at most " +
                                    std::to_string(kMaxImageSide) + " pixels a side and " +
                                    std::to_string(kMaxImagePixels) + " pixels in all.");
    }
    if (!finiteMatrix(o.projection)) {
        throw std::invalid_argument("The projection matrix P has a value that is not finite.");
    }
    Mat4d inv;
    if (!invert(o.projection, inv)) {
        throw std::invalid_argument("The projection matrix P is singular.");
    }
    // κ∞ beyond 1e14 leaves double P⁻¹ with fewer than two correct digits.
    const double kappa = normInf(o.projection) * normInf(inv);
    if (!(kappa < 1e14)) {
        throw std::invalid_argument(
            "The projection matrix P is too ill-conditioned to invert "
            "reliably.");
    }
    if (!std::isfinite(o.step) || !(o.step > 0.0f)) {
        throw std::invalid_argument("The step must be a positive, finite number of voxels.");
    }
    if (o.step < 1e-3f) {
        throw std::invalid_argument(
            "The step is below 0.001 voxel; that many samples per ray is "
            "not a sensible request.");
    }
    if (!(o.ertThreshold > 0.0f && o.ertThreshold <= 1.0f)) {
        throw std::invalid_argument(
            "The early-ray-termination threshold must lie in (0, 1]; "
            "1 turns it off.");
    }
    if (int(o.clipPlanes.size()) > kMaxClipPlanes) {
        throw std::invalid_argument("At most " + std::to_string(kMaxClipPlanes) +
                                    " clip planes are supported.");
    }
    for (const Vec4d& p : o.clipPlanes) {
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) ||
            !std::isfinite(p.w)) {
            throw std::invalid_argument("A clip plane has a value that is not finite.");
        }
    }
    if (o.brickSizes.empty() || int(o.brickSizes.size()) > kMaxSkipLevels) {
        throw std::invalid_argument("The skip pyramid needs between 1 and " +
                                    std::to_string(kMaxSkipLevels) + " brick sizes.");
    }
    for (std::size_t i = 0; i < o.brickSizes.size(); ++i) {
        if (o.brickSizes[i] < 2 || o.brickSizes[i] > 1024 ||
            (i > 0 && o.brickSizes[i] <= o.brickSizes[i - 1])) {
            throw std::invalid_argument(
                "Brick sizes must lie in [2, 1024] and increase from fine "
                "to coarse.");
        }
    }
    if (!(o.theta >= 0.0f && o.theta < 1.0f)) {
        throw std::invalid_argument("The skipping threshold theta must lie in [0, 1).");
    }
    if (o.lut1DSize < 2 || o.lut1DSize > 65536) {
        throw std::invalid_argument("The 1D table size must lie in [2, 65536].");
    }
    if (o.lut2DSize < 2 || o.lut2DSize > 4096) {
        throw std::invalid_argument("The pre-integrated table size must lie in [2, 4096].");
    }
}

struct CpuRenderer::Impl {
    const Volume* volume = nullptr;
    ThreadPool pool;
    std::optional<SkipPyramid> pyramid;
    Mat4d gradientToPatient;
    // Central differences for shaded frames (int16 volumes whose values fit, built on the first
    // shaded float32 frame that asks for it).
    std::optional<CpuGradientVolume> gradient;
    bool gradientUnfit = false;
    const CpuGradientVolume* gradientFor(const RenderOptions& o);

    // Tables of the last transfer function, rebuilt only when it or their settings change.
    std::optional<TransferFunction> tablesTf;
    int tablesLut1D = 0, tablesLut2D = 0;
    TfLut1D lut1d;
    TfLut2D lut2d;
    TfRangeTable range;
    // The classification of the pyramid for (TF, theta, widen).
    std::optional<TransferFunction> classTf;
    float classTheta = -1.0f;
    double classWiden = -1.0;

    // Segments: the label volume, the segments per brick of each pyramid level (for the brick
    // sizes `masksFor`), the tables, and the levels' classification for (tables, visibility,
    // theta, widen).
    std::optional<SegmentLabels> labels;
    std::vector<std::vector<LabelMask>> masks;
    std::vector<int> masksFor;
    SegmentTables segTables;
    struct SegmentClassKey {
        std::uint64_t tables = 0;
        std::array<std::int16_t, kMaxSegments> table{};
        float theta = -1.0f;
        double widen = -1.0;
        std::vector<int> brickSizes;
        bool operator==(const SegmentClassKey&) const = default;
    };
    std::optional<SegmentClassKey> segClassKey;
    std::vector<std::vector<std::uint8_t>> segOccupancy;  ///< per level, fine to coarse
    std::vector<std::vector<float>> segMinOpacity;

    void prepareSegments(const RenderOptions& o, const TransferFunction& tf, FrameParams& fp);

    Impl(const Volume& v, int threads) : volume(&v), pool(threads) {}
};

CpuRenderer::CpuRenderer(const Volume& volume, int threads)
    : mImpl(std::make_unique<Impl>(volume, threads)) {
    const auto& d = volume.dims;
    if (d[0] <= 0 || d[1] <= 0 || d[2] <= 0 || volume.voxelCount() == 0) {
        throw std::invalid_argument("The volume is empty.");
    }
    Mat4d inv;
    if (!finiteMatrix(volume.indexToPatient) || !invert(volume.indexToPatient, inv)) {
        throw std::invalid_argument(
            "The volume's IndexToPatient matrix is singular or not "
            "finite.");
    }
    mImpl->gradientToPatient = transpose(inv);
    mImpl->pyramid.emplace(volume, RenderOptions{}.brickSizes, mImpl->pool);
}

CpuRenderer::~CpuRenderer() = default;

int CpuRenderer::threadCount() const { return mImpl->pool.size(); }

void CpuRenderer::setLabels(const Volume& labelMap) {
    Impl& s = *mImpl;
    if (labelMap.dims != s.volume->dims) {
        throw std::invalid_argument("The label map's dims differ from the volume's.");
    }
    s.labels.emplace(labelMap);
    s.masks.clear();
    s.masksFor.clear();
    s.segClassKey.reset();
}

void CpuRenderer::clearLabels() {
    Impl& s = *mImpl;
    s.labels.reset();
    s.masks.clear();
    s.masksFor.clear();
    s.segClassKey.reset();
}

bool CpuRenderer::hasLabels() const { return mImpl->labels.has_value(); }

FrameParams prepareFrameGeometry(const Volume& vol, const RenderOptions& o) {
    validateRenderOptions(o);
    const auto& d = vol.dims;
    if (d[0] <= 0 || d[1] <= 0 || d[2] <= 0 || vol.voxelCount() == 0) {
        throw std::invalid_argument("The volume is empty.");
    }
    Mat4d inv;
    if (!finiteMatrix(vol.indexToPatient) || !invert(vol.indexToPatient, inv)) {
        throw std::invalid_argument(
            "The volume's IndexToPatient matrix is singular or not "
            "finite.");
    }
    static const std::vector<float> jitter = makeJitterTable();
    FrameParams fp;
    invert(o.projection, fp.invP);
    fp.indexToPatient = vol.indexToPatient;
    fp.gradientToPatient = transpose(inv);
    fp.width = o.width;
    fp.height = o.height;
    fp.nx = vol.dims[0];
    fp.ny = vol.dims[1];
    fp.nz = vol.dims[2];
    fp.mode = o.mode;
    fp.preintegrate = o.preintegrate && o.mode == IntegrationMode::Composite;
    fp.shade = o.shade && o.mode == IntegrationMode::Composite;
    fp.step = o.step;
    fp.ertThreshold = o.ertThreshold;
    fp.numPlanes = int(o.clipPlanes.size());
    for (int k = 0; k < fp.numPlanes; ++k) fp.planes[k] = o.clipPlanes[std::size_t(k)];
    if (o.jitter) {
        fp.jitter = jitter.data();
        fp.jitterSize = kJitterSize;
    }
    return fp;
}

void setTransparentValues(FrameParams& fp, const TransferFunction& tf, const RenderOptions& o) {
    if (!o.cullTransparentValues || fp.mode != IntegrationMode::Composite || fp.tf1d.n < 2) return;
    double spacing = 1.0 / fp.tf1d.scale;
    if (fp.preintegrate) spacing = std::max(spacing, 1.0 / fp.tf2d.scale);
    const auto [zeroBelow, zeroAbove] = tf.zeroOpacityBounds();
    // ±∞ stay ±∞ (no such range; an α of 0 everywhere gives +∞ below: every value culled).
    fp.transparentBelow = float(zeroBelow - 2.0 * spacing);
    fp.transparentAbove = float(zeroAbove + 2.0 * spacing);
}

/// The segments of a frame (composite only): tables, visibility, and with skipping the levels'
/// classification by the segments present in each brick, recomputed only when one of those
/// changed (a toggle reclassifies; the pyramid and the masks stay).
void CpuRenderer::Impl::prepareSegments(const RenderOptions& o, const TransferFunction& tf, FrameParams& fp) {
    Impl& s = *this;
    s.segTables.update(*s.labels, tf, o, s.volume->valueRange());  // validates the labels named
    if (fp.mode != IntegrationMode::Composite) return;
    const std::array<std::int16_t, kMaxSegments> table = s.segTables.segmentTables(*s.labels, o);
    fp.segments.index = s.labels->indices().data();
    std::copy(table.begin(), table.end(), fp.segments.table);
    fp.segments.tf1d = s.segTables.view1D(s.segTables.entries1D().data());
    if (fp.preintegrate) fp.segments.tf2d = s.segTables.view2D(s.segTables.entries2D().data());
    if (!o.skip) return;
    const SkipPyramid& pyr = *s.pyramid;
    const int levels = pyr.levelCount();
    if (s.masksFor != pyr.brickSizes()) {
        s.masks.clear();
        for (int l = 0; l < levels; ++l)
            s.masks.push_back(s.labels->brickMasks(pyr.level(l).brickSize, pyr.level(l).bricks));
        s.masksFor = pyr.brickSizes();
    }
    SegmentClassKey key{s.segTables.version(), table, o.theta,
                                           s.segTables.widen(fp.preintegrate), pyr.brickSizes()};
    if (!s.segClassKey || !(*s.segClassKey == key)) {
        s.segOccupancy.resize(std::size_t(levels));
        s.segMinOpacity.resize(std::size_t(levels));
        for (int l = 0; l < levels; ++l) {
            s.segTables.classify(pyr.level(l).minMax.data(), s.masks[std::size_t(l)], table, o.theta, key.widen,
                                 s.segOccupancy[std::size_t(l)], s.segMinOpacity[std::size_t(l)]);
        }
        s.segClassKey = std::move(key);
    }
    for (int l = 0; l < levels; ++l) {  // fp's levels run coarse to fine
        fp.skipLevels[l].occupancy = s.segOccupancy[std::size_t(levels - 1 - l)].data();
        fp.skipLevels[l].minOpacity = s.segMinOpacity[std::size_t(levels - 1 - l)].data();
    }
}

const CpuGradientVolume* CpuRenderer::Impl::gradientFor(const RenderOptions& o) {
    if (!o.gradientVolume || o.float64 || !o.shade || o.mode != IntegrationMode::Composite ||
        gradientUnfit)
        return nullptr;
    if (!gradient) {
        const auto* v = std::get_if<std::vector<std::int16_t>>(&volume->storage());
        const auto vr = volume->valueRange();
        if (!v || !CpuGradientVolume::fits(vr[0], vr[1])) {
            gradientUnfit = true;
            return nullptr;
        }
        gradient.emplace(volume->view<std::int16_t>(), &pool);
    }
    return &*gradient;
}

FrameParams CpuRenderer::prepareFrame(const RenderOptions& o, const TransferFunction& tf) {
    Impl& s = *mImpl;
    const Volume& vol = *s.volume;
    FrameParams fp = prepareFrameGeometry(vol, o);  // validates first, as before

    // TF tables span the TF's keypoints and the volume's values, so a pre-integrated segment is
    // never cut short by clamping.
    if (!s.tablesTf || !(*s.tablesTf == tf) || s.tablesLut1D != o.lut1DSize) {
        const auto vr = vol.valueRange();
        const double lo = std::min(tf.xMin(), vr[0]);
        const double hi = std::max(tf.xMax(), vr[1]);
        s.lut1d = buildLut1D(tf, lo, hi, o.lut1DSize);
        s.range = TfRangeTable(s.lut1d, kRangeBins);
        s.lut2d = TfLut2D{};
        s.tablesLut2D = 0;
        s.tablesTf = tf;
        s.tablesLut1D = o.lut1DSize;
        s.classTf.reset();
    }
    if (o.preintegrate && s.tablesLut2D != o.lut2DSize) {
        s.lut2d = buildLut2D(tf, s.lut1d.lo, s.lut1d.hi, o.lut2DSize);
        s.tablesLut2D = o.lut2DSize;
    }
    if (o.skip) {
        if (s.pyramid->brickSizes() != o.brickSizes) {
            s.pyramid.emplace(vol, o.brickSizes, s.pool);
            s.classTf.reset();
        }
        // Bilinear T2D lookups reach one grid cell beyond a segment's values.
        const double widen =
            o.preintegrate ? (s.lut2d.hi - s.lut2d.lo) / double(s.lut2d.n - 1) : 0.0;
        if (!s.classTf || !(*s.classTf == tf) || s.classTheta != o.theta || s.classWiden != widen) {
            s.pyramid->classify(tf, s.range, o.theta, widen);
            s.classTf = tf;
            s.classTheta = o.theta;
            s.classWiden = widen;
        }
    }

    fp.tf1d = s.lut1d.view();
    if (fp.preintegrate) fp.tf2d = s.lut2d.view();
    setTransparentValues(fp, tf, o);
    if (o.skip) {
        const int levels = s.pyramid->levelCount();
        fp.numSkipLevels = levels;
        for (int l = 0; l < levels; ++l) fp.skipLevels[l] = s.pyramid->view(levels - 1 - l);
    }
    if (s.labels) {
        s.prepareSegments(o, tf, fp);
    } else if (!o.hiddenLabels.empty() || !o.segmentTfs.empty()) {
        throw std::invalid_argument("Hidden labels and segment TFs need a label volume.");
    }
    return fp;
}

void CpuRenderer::render(const RenderOptions& o, const TransferFunction& tf,
                         std::vector<float>& rgba, RenderStats* stats) {
    const auto start = std::chrono::steady_clock::now();
    const FrameParams fp = prepareFrame(o, tf);
    Impl& s = *mImpl;
    const Volume& vol = *s.volume;
    const CpuGradientVolume* gradient = fp.shade ? s.gradientFor(o) : nullptr;

    rgba.resize(std::size_t(o.width) * std::size_t(o.height) * 4);
    const int tilesX = (o.width + kTileSize - 1) / kTileSize;
    const int tilesY = (o.height + kTileSize - 1) / kTileSize;
    std::vector<RenderStats> tileStats(std::size_t(tilesX) * tilesY);  // sample counts per tile
    float* out = rgba.data();

    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            const VolumeView<T> view{voxels.data(), fp.nx, fp.ny, fp.nz};
            dispatchKernel(fp, o.float64, [&](auto config) {
                using C = decltype(config);
                using Real = typename C::Real;
                const TrilinearSampler<T, Real> plain{view};
                auto run = [&](const auto& sampler) {
                    using S = std::decay_t<decltype(sampler)>;
                    s.pool.parallelFor(tilesX * tilesY, [&](int tile) {
                        const int tx = tile % tilesX, ty = tile / tilesX;
                        const int x1 = std::min(o.width, (tx + 1) * kTileSize);
                        const int y1 = std::min(o.height, (ty + 1) * kTileSize);
                        RenderStats
                            ts;  // summed here, stored once: neighbouring tiles share cache lines
                        for (int y = ty * kTileSize; y < y1; ++y) {
                            for (int x = tx * kTileSize; x < x1; ++x) {
                                const int i = y * o.width + x;
                                const PixelStats ps =
                                    renderPixel<S, typename C::Tf, typename C::Mode,
                                                typename C::Shade, Real>(i, fp, sampler,
                                                                         out + std::size_t(i) * 4);
                                ts.samplesTaken += ps.taken;
                                ts.samplesSkipped += ps.skipped;
                                ts.samplesVisible += ps.visible;
                            }
                        }
                        tileStats[std::size_t(tile)] = ts;
                    });
                };
                if constexpr (std::is_same_v<T, std::int16_t> && std::is_same_v<Real, float> &&
                              C::Shade::kShaded) {
                    if (gradient) {
                        run(CpuGradientSampler<Real>{{view}, gradient->data()});
                        return;
                    }
                }
                run(plain);
            });
        },
        vol.storage());

    if (stats) {
        *stats = RenderStats{};
        for (const RenderStats& ts : tileStats) {
            stats->samplesTaken += ts.samplesTaken;
            stats->samplesSkipped += ts.samplesSkipped;
            stats->samplesVisible += ts.samplesVisible;
        }
        stats->milliseconds =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                .count();
    }
}

}  // namespace vx
