// vx_lane_work: how a lone frame's work falls on the CUDA backend's warps (issue 5). Runs the
// breadth-first passes and the integration pass on the host (breadth_first.h, the code the kernels
// run) and counts, per thread of the integration kernel's lane layout, the samples it takes: a
// warp is one row of 8 pixels × 4 pieces with 4 pieces a ray, and 8 × 4 pixels with whole rays.
// Prints per preset and view: the samples, the lane-steps the warps execute (32 × their longest
// lane), their ratio (SIMT efficiency) and the distribution of a warp's longest lane, with pieces
// that stop behind a terminated piece (FrameParams::pieceRound 8) and without (0), and with a
// warp's 32 lanes shared among its 8 rays by their samples instead of 4 each (a layout the kernel
// does not have: measured here first, fifteenth session, it left the longest lanes as they were,
// since a warp's neighbouring rays are about as long as each other).
// Usage: vx_lane_work VOLUME PRESET.json... [--resample-z N] [--size N] [--views AZ,AZ,...]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "vx/geometry/camera.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/breadth_first.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/samplers.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/resample.h"

using namespace vx;

namespace {

constexpr int kTile = 8;

struct Summary {
    double samples = 0, laneSteps = 0;
    std::vector<int> warpMax;
    /// The warps that take a sample, and the lane-steps and warps were the rays with samples to
    /// take packed together first (in tile order), the others left out of the integration kernel.
    int busyWarps = 0, packedWarps = 0;
    double packedLaneSteps = 0;
};

/// The frame of view `az` (shaded, pre-integrated, as the benchmarks' frames), its pieces taking
/// rounds of `round` samples (FrameParams::pieceRound).
FrameParams laneFrame(const Volume& v, CpuRenderer& cpu, const TransferFunction& tf, double az, int size, int round) {
    RenderOptions o;
    o.width = o.height = size;
    o.shade = o.preintegrate = true;
    o.projection = projectionForNamedView({az, 0, 1}, v.dims, v.indexToPatient, size, size);
    FrameParams fp = cpu.prepareFrame(o, tf);
    fp.pieceRound = round;
    if (fp.numSkipLevels < 1) throw std::runtime_error("skipping is off: no breadth-first passes");
    return fp;
}

/// The samples the TR's breadth-first passes leave pixel (px, py) to integrate, and its ray's set-up.
SampleRuns runsOf(int px, int py, const FrameParams& fp, RayStart<float>& start) {
    SampleRuns runs;
    skipPasses<float>(px, py, fp, false, &runs, &start);
    return runs;
}

/// One frame's per-thread sample counts in `segments` pieces a ray, folded into the kernel's warps.
Summary laneWork(const Volume& v, CpuRenderer& cpu, const TransferFunction& tf, double az, int size, int segments,
                 bool stopBehind) {
    const FrameParams fp = laneFrame(v, cpu, tf, az, size, stopBehind ? FrameParams{}.pieceRound : 0);
    const VolumeView<std::int16_t> view{v.voxels<std::int16_t>().data(), v.dims[0], v.dims[1], v.dims[2]};
    const TrilinearSampler<std::int16_t, float> sampler{view};
    std::vector<int> cost(std::size_t(size) * size * segments, 0);
    std::vector<char> hasRuns(std::size_t(size) * size, 0);
    for (int i = 0; i < size * size; ++i) {
        const int px = i % size, py = i / size;
        RayStart<float> start;
        const SampleRuns runs = runsOf(px, py, fp, start);
        hasRuns[std::size_t(i)] = runs.count > 0 && start.count > 0;
        Vec4<float> c;
        PixelStats perPiece[kMaxRayPieces];
        integratePieces<TrilinearSampler<std::int16_t, float>, TfPreintegrated, BlinnPhongHeadlight, float>(
            start, fp, sampler, &runs, segments, c, perPiece);
        for (int k = 0; k < segments; ++k) cost[std::size_t(i) * segments + k] = int(perPiece[k].taken);
    }
    Summary s;
    // A warp holds 32 / segments pixels of a tile, row by row: 4 rows of whole rays, 1 row of 4
    // pieces, half a row of 8.
    const int pixelsPerWarp = 32 / segments;
    std::vector<int> packed;  // the pixels with runs, in the order the kernel's tiles take them
    for (int ty = 0; ty < size / kTile; ++ty)
        for (int tx = 0; tx < size / kTile; ++tx)
            for (int first = 0; first < kTile * kTile; first += pixelsPerWarp) {
                int longest = 0;
                for (int p = first; p < first + pixelsPerWarp; ++p) {
                    const int x = p % kTile, y = p / kTile;
                    const int i = (ty * kTile + y) * size + tx * kTile + x;
                    if (hasRuns[std::size_t(i)]) packed.push_back(i);
                    for (int k = 0; k < segments; ++k) {
                        const int c = cost[std::size_t(i) * segments + k];
                        s.samples += c;
                        longest = std::max(longest, c);
                    }
                }
                s.laneSteps += 32.0 * longest;
                s.warpMax.push_back(longest);
                if (longest > 0) ++s.busyWarps;
            }
    for (std::size_t first = 0; first < packed.size(); first += std::size_t(pixelsPerWarp)) {
        int longest = 0;
        for (std::size_t p = first; p < std::min(packed.size(), first + std::size_t(pixelsPerWarp)); ++p)
            for (int k = 0; k < segments; ++k) longest = std::max(longest, cost[std::size_t(packed[p]) * segments + k]);
        s.packedLaneSteps += 32.0 * longest;
        ++s.packedWarps;
    }
    std::sort(s.warpMax.begin(), s.warpMax.end());
    return s;
}

/// The 32 lanes of a warp shared among its `rays` rays by their samples: one lane each, the other
/// 32 − rays in proportion to the samples, the few left by rounding each to the ray whose pieces are
/// then longest.
void shareLanes(const int* samples, int rays, int* lanes) {
    long total = 0;
    for (int r = 0; r < rays; ++r) total += samples[r];
    int used = 0;
    for (int r = 0; r < rays; ++r) {
        lanes[r] = 1 + (total > 0 ? int((long(32 - rays) * samples[r]) / total) : 0);
        used += lanes[r];
    }
    for (; used < 32; ++used) {
        int best = 0;
        for (int r = 1; r < rays; ++r)
            if (long(samples[r]) * lanes[best] > long(samples[best]) * lanes[r]) best = r;
        ++lanes[best];
    }
}

/// As laneWork with 4 pieces' layout (a warp = a row of 8 pixels), but each warp's 32 lanes shared
/// among its 8 rays by their samples (shareLanes), the pieces stopping behind a terminated one.
Summary laneWorkBalanced(const Volume& v, CpuRenderer& cpu, const TransferFunction& tf, double az, int size,
                         int round) {
    using Sampler = TrilinearSampler<std::int16_t, float>;
    using Piece = RunPiece<Sampler, TfPreintegrated, BlinnPhongHeadlight, float>;
    const FrameParams fp = laneFrame(v, cpu, tf, az, size, round);
    const VolumeView<std::int16_t> view{v.voxels<std::int16_t>().data(), v.dims[0], v.dims[1], v.dims[2]};
    const Sampler sampler{view};
    Summary s;
    for (int py = 0; py < size; ++py)
        for (int x0 = 0; x0 < size; x0 += kTile) {
            SampleRuns runs[kTile];
            RayStart<float> starts[kTile];
            int samples[kTile], lanes[kTile];
            for (int r = 0; r < kTile; ++r) {
                runs[r] = runsOf(x0 + r, py, fp, starts[r]);
                samples[r] = 0;
                for (int k = 0; k < runs[r].count; ++k) samples[r] += runs[r].end[k] - runs[r].begin[k];
            }
            shareLanes(samples, kTile, lanes);
            int longest = 0;
            for (int r = 0; r < kTile; ++r) {
                // integratePieces's rounds, spelled out: a ray may get up to 25 lanes here, more
                // than its kMaxRayPieces.
                std::vector<Piece> pieces;
                for (int k = 0; k < lanes[r]; ++k)
                    pieces.push_back(Piece::start(starts[r], fp, sampler, &runs[r], k, lanes[r]));
                bool going = true;
                while (going) {
                    going = false;
                    for (Piece& pc : pieces)
                        if (pc.more()) pc.advance(Piece::roundOf(fp));
                    bool frontEnded = false;
                    for (Piece& pc : pieces) {
                        if (frontEnded && fp.pieceRound > 0 && pc.more()) pc.stop();
                        frontEnded = frontEnded || pc.terminated;
                        going = going || pc.more();
                    }
                }
                for (const Piece& pc : pieces) {
                    s.samples += pc.m.taken;
                    longest = std::max(longest, int(pc.m.taken));
                }
            }
            s.laneSteps += 32.0 * longest;
            s.warpMax.push_back(longest);
        }
    std::sort(s.warpMax.begin(), s.warpMax.end());
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s VOLUME PRESET.json... [--resample-z N] [--size N] [--views AZ,AZ,...]\n", argv[0]);
        return 2;
    }
    std::vector<std::string> presets;
    int resampleZ = 512, size = 512;
    std::vector<double> views{0.0, 45.0};
    for (int i = 2; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--resample-z") && i + 1 < argc) {
            resampleZ = std::atoi(argv[++i]);
        } else if (!std::strcmp(argv[i], "--size") && i + 1 < argc) {
            size = std::atoi(argv[++i]);
        } else if (!std::strcmp(argv[i], "--views") && i + 1 < argc) {
            views.clear();
            std::stringstream list(argv[++i]);
            for (std::string az; std::getline(list, az, ',');) views.push_back(std::atof(az.c_str()));
        } else {
            presets.push_back(argv[i]);
        }
    }
    if (size < kTile || size % kTile != 0) {
        std::fprintf(stderr, "--size must be a positive multiple of %d\n", kTile);
        return 2;
    }
    try {
        Volume v = loadVolume(argv[1]);
        if (v.type() != ScalarType::Int16) throw std::runtime_error("an int16 volume (CT) is expected");
        if (resampleZ > 0) v = resampleTrilinear(v, {v.dims[0], v.dims[1], resampleZ});
        CpuRenderer cpu(v, 0);
        for (const std::string& p : presets) {
            const TransferFunction tf = TransferFunction::load(p);
            for (const double az : views)
                for (const int segments : {1, 4, 8, 0})
                for (const bool stopBehind : {false, true}) {
                    if ((segments == 1 || segments == 0) && !stopBehind) continue;
                    const Summary s = segments == 0 ? laneWorkBalanced(v, cpu, tf, az, size, 8)
                                                    : laneWork(v, cpu, tf, az, size, segments, stopBehind);
                    const std::vector<int>& m = s.warpMax;
                    if (segments == 0) std::printf("(lanes shared by samples) ");
                    std::printf("%s az %.0f, %d piece%s a ray%s: samples %.2f M, lane-steps %.2f M, SIMT efficiency %.2f; "
                                "a warp's longest lane: mean %.0f, p50 %d, p99 %d, max %d\n",
                                tf.name().c_str(), az, segments, segments > 1 ? "s" : "",
                                segments > 1 ? (stopBehind ? ", stopping behind" : ", each to its end") : "", s.samples / 1e6,
                                s.laneSteps / 1e6, s.laneSteps > 0 ? s.samples / s.laneSteps : 0.0,
                                s.laneSteps / 32.0 / double(m.size()), m[m.size() / 2], m[m.size() * 99 / 100], m.back());
                    if (segments != 0)
                        std::printf("    warps %zu, %d of them taking samples; the rays with runs packed: %d warps, "
                                    "lane-steps %.2f M, SIMT efficiency %.2f\n",
                                    m.size(), s.busyWarps, s.packedWarps, s.packedLaneSteps / 1e6,
                                    s.packedLaneSteps > 0 ? s.samples / s.packedLaneSteps : 0.0);
                }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_lane_work: %s\n", e.what());
        return 1;
    }
    return 0;
}
