// The CUDA backend: CudaRenderer (cuda_renderer.h). One thread per pixel runs the shared
// renderPixel; blockIdx.z selects the frame of a batch.

#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <variant>

#include "cuda_check.h"
#include "device_buffer.h"
#include "tex_sampler.cuh"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/dispatch.h"
#include "vx/kernels/march.h"
#include "vx/kernels/samplers.h"

namespace vx {
namespace {

// 8 × 8 pixel tiles: neighbouring rays of a warp walk neighbouring voxels and bricks (coherent
// texture and pyramid fetches), and a 512² frame still gives 4096 blocks.
constexpr int kTileX = 8, kTileY = 8;

template <class Sampler, class Config, bool kRgba8>
__global__ void renderFramesKernel(const FrameParams* __restrict__ frames, Sampler sampler, void* out,
                                   unsigned long long* counters) {
    const int frame = int(blockIdx.z);
    const FrameParams& fp = frames[frame];
    const int x = int(blockIdx.x) * kTileX + int(threadIdx.x);
    const int y = int(blockIdx.y) * kTileY + int(threadIdx.y);
    const bool inside = x < fp.width && y < fp.height;
    PixelStats ps;
    if (inside) {
        const int i = y * fp.width + x;
        const std::int64_t pixel = std::int64_t(frame) * fp.width * fp.height + i;
        float rgba[4];
        ps = renderPixel<Sampler, typename Config::Tf, typename Config::Mode, typename Config::Shade,
                         typename Config::Real>(i, fp, sampler, rgba);
        if constexpr (kRgba8) {
            uchar4 q;
            q.x = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[0]) * 255.0f));
            q.y = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[1]) * 255.0f));
            q.z = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[2]) * 255.0f));
            q.w = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[3]) * 255.0f));
            static_cast<uchar4*>(out)[pixel] = q;
        } else {
            static_cast<float4*>(out)[pixel] = make_float4(rgba[0], rgba[1], rgba[2], rgba[3]);
        }
    }
    if (counters != nullptr) {  // one atomic per warp
        unsigned long long taken = ps.taken, skipped = ps.skipped;
        for (int o = 16; o > 0; o >>= 1) {
            taken += __shfl_down_sync(0xffffffffu, taken, o);
            skipped += __shfl_down_sync(0xffffffffu, skipped, o);
        }
        if ((threadIdx.y * kTileX + threadIdx.x) % 32 == 0) {
            atomicAdd(&counters[0], taken);
            atomicAdd(&counters[1], skipped);
        }
    }
}

cudaChannelFormatDesc channelFor(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return cudaCreateChannelDesc<unsigned char>();
        case ScalarType::Int16: return cudaCreateChannelDesc<short>();
        case ScalarType::UInt16: return cudaCreateChannelDesc<unsigned short>();
        case ScalarType::Float32: return cudaCreateChannelDesc<float>();
    }
    return cudaCreateChannelDesc<float>();
}

/// Normalised texture reads of integer types return stored / (2^bits − 1) (signed: / (2^(bits−1) − 1)).
float normalisedScale(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return 255.0f;
        case ScalarType::Int16: return 32767.0f;
        case ScalarType::UInt16: return 65535.0f;
        case ScalarType::Float32: return 1.0f;
    }
    return 1.0f;
}

}  // namespace

struct CudaRenderer::Impl {
    const Volume* volume = nullptr;
    int device = 0;
    CpuRenderer host;  ///< host-side frame preparation (tables, pyramid, classification)
    DeviceBuffer voxels;
    cudaArray_t array = nullptr;
    cudaTextureObject_t tex = 0;
    DeviceBuffer tf1d, tf2d, jitter, frames, output, counters;
    std::vector<DeviceBuffer> minMax, occupancy, minOpacity;  ///< per pyramid level, as prepareFrame orders them
    // What the device tables were uploaded for.
    std::optional<TransferFunction> tablesTf;
    int tablesLut1D = 0, tablesLut2D = 0;
    bool tablesPre = false, tablesSkip = false;
    float tablesTheta = -1.0f;
    std::vector<int> tablesBricks;
    void* pinned = nullptr;
    std::size_t pinnedBytes = 0;
    bool poison = false;
    cudaEvent_t start = nullptr, stop = nullptr;

    Impl(const Volume& v, int dev) : volume(&v), device(dev), host(v, 0) {}
    ~Impl() {
        if (tex) cudaDestroyTextureObject(tex);
        if (array) cudaFreeArray(array);
        if (pinned) cudaFreeHost(pinned);
        if (start) cudaEventDestroy(start);
        if (stop) cudaEventDestroy(stop);
    }

    void* pinnedFor(std::size_t bytes) {
        if (bytes > pinnedBytes) {
            if (pinned) cudaFreeHost(pinned);
            pinned = nullptr;
            pinnedBytes = 0;
            VX_CUDA_CHECK(cudaMallocHost(&pinned, bytes));
            pinnedBytes = bytes;
        }
        return pinned;
    }

    /// The frame with device pointers; uploads tables when the TF or the table settings changed.
    FrameParams prepare(const RenderOptions& o, const TransferFunction& tf) {
        FrameParams fp = host.prepareFrame(o, tf);
        const bool stale = !tablesTf || !(*tablesTf == tf) || tablesLut1D != o.lut1DSize ||
                           tablesLut2D != (fp.preintegrate ? o.lut2DSize : 0) || tablesPre != fp.preintegrate ||
                           tablesSkip != o.skip || tablesTheta != o.theta || tablesBricks != o.brickSizes;
        if (stale) {
            tf1d.upload(fp.tf1d.rgba, std::size_t(fp.tf1d.n));
            if (fp.preintegrate) tf2d.upload(fp.tf2d.rgba, std::size_t(fp.tf2d.n) * std::size_t(fp.tf2d.n));
            if (fp.jitter) jitter.upload(fp.jitter, std::size_t(fp.jitterSize) * std::size_t(fp.jitterSize));
            // Every pointer of a SkipLevelView must be replaced by a device copy (FrameParams carries
            // only views; a host pointer left behind would fault on the device).
            minMax.resize(std::size_t(fp.numSkipLevels));
            occupancy.resize(std::size_t(fp.numSkipLevels));
            minOpacity.resize(std::size_t(fp.numSkipLevels));
            for (int l = 0; l < fp.numSkipLevels; ++l) {
                const SkipLevelView& h = fp.skipLevels[l];
                const std::size_t bricks = std::size_t(h.nbx) * h.nby * h.nbz;
                minMax[std::size_t(l)].upload(h.minMax, 2 * bricks);
                occupancy[std::size_t(l)].upload(h.occupancy, bricks);
                if (h.minOpacity) minOpacity[std::size_t(l)].upload(h.minOpacity, bricks);
            }
            tablesTf = tf;
            tablesLut1D = o.lut1DSize;
            tablesLut2D = fp.preintegrate ? o.lut2DSize : 0;
            tablesPre = fp.preintegrate;
            tablesSkip = o.skip;
            tablesTheta = o.theta;
            tablesBricks = o.brickSizes;
        } else if (fp.jitter && jitter.bytes() == 0) {
            jitter.upload(fp.jitter, std::size_t(fp.jitterSize) * std::size_t(fp.jitterSize));
        }
        fp.tf1d.rgba = tf1d.get<Vec4f>();
        if (fp.preintegrate) fp.tf2d.rgba = tf2d.get<Vec4f>();
        if (fp.jitter) fp.jitter = jitter.get<float>();
        for (int l = 0; l < fp.numSkipLevels; ++l) {
            SkipLevelView& d = fp.skipLevels[l];
            d.minMax = minMax[std::size_t(l)].get<float>();
            d.occupancy = occupancy[std::size_t(l)].get<std::uint8_t>();
            if (d.minOpacity) d.minOpacity = minOpacity[std::size_t(l)].get<float>();
        }
        return fp;
    }

    /// Launches the frames (already in `frames` on the device) with the configuration of `first`.
    template <bool kRgba8>
    void launch(const FrameParams& first, int count, bool float64, GpuSampler sampler, unsigned long long* ctr) {
        const dim3 block(kTileX, kTileY, 1);
        const dim3 grid(unsigned((first.width + kTileX - 1) / kTileX), unsigned((first.height + kTileY - 1) / kTileY),
                        unsigned(count));
        const FrameParams* df = frames.get<FrameParams>();
        void* out = output.get<void>();
        if (sampler == GpuSampler::Hardware) {
            if (float64) throw std::invalid_argument("The hardware sampler filters in float32; float64 needs the software sampler.");
            const TexSampler s{tex, normalisedScale(volume->type())};
            dispatchKernel(first, false, [&](auto config) {
                using C = decltype(config);
                if constexpr (std::is_same_v<typename C::Real, float>)
                    renderFramesKernel<TexSampler, C, kRgba8><<<grid, block>>>(df, s, out, ctr);
            });
        } else {
            std::visit(
                [&](const auto& host_voxels) {
                    using T = typename std::decay_t<decltype(host_voxels)>::value_type;
                    const VolumeView<T> view{voxels.get<T>(), volume->dims[0], volume->dims[1], volume->dims[2]};
                    dispatchKernel(first, float64, [&](auto config) {
                        using C = decltype(config);
                        const TrilinearSampler<T, typename C::Real> s{view};
                        renderFramesKernel<TrilinearSampler<T, typename C::Real>, C, kRgba8>
                            <<<grid, block>>>(df, s, out, ctr);
                    });
                },
                volume->storage());
        }
        VX_CUDA_CHECK_LAUNCH();
    }
};

CudaRenderer::CudaRenderer(const Volume& volume, int device) : mImpl(std::make_unique<Impl>(volume, device)) {
    Impl& m = *mImpl;
    int count = 0;
    VX_CUDA_CHECK(cudaGetDeviceCount(&count));
    if (device < 0 || device >= count)
        throw std::invalid_argument("No CUDA device " + std::to_string(device) + " (" + std::to_string(count) + " found).");
    VX_CUDA_CHECK(cudaSetDevice(device));
    VX_CUDA_CHECK(cudaEventCreate(&m.start));
    VX_CUDA_CHECK(cudaEventCreate(&m.stop));
    // Linear copy for the software sampler.
    std::visit([&](const auto& v) { m.voxels.upload(v.data(), v.size()); }, volume.storage());
    // 3D texture for the hardware sampler.
    const cudaChannelFormatDesc ch = channelFor(volume.type());
    const cudaExtent extent = make_cudaExtent(std::size_t(volume.dims[0]), std::size_t(volume.dims[1]),
                                              std::size_t(volume.dims[2]));
    VX_CUDA_CHECK(cudaMalloc3DArray(&m.array, &ch, extent));
    cudaMemcpy3DParms copy{};
    std::visit(
        [&](const auto& v) {
            copy.srcPtr = make_cudaPitchedPtr(const_cast<void*>(static_cast<const void*>(v.data())),
                                              std::size_t(volume.dims[0]) * byteSize(volume.type()),
                                              std::size_t(volume.dims[0]), std::size_t(volume.dims[1]));
        },
        volume.storage());
    copy.dstArray = m.array;
    copy.extent = extent;
    copy.kind = cudaMemcpyHostToDevice;
    VX_CUDA_CHECK(cudaMemcpy3D(&copy));
    cudaResourceDesc res{};
    res.resType = cudaResourceTypeArray;
    res.res.array.array = m.array;
    cudaTextureDesc td{};
    td.addressMode[0] = td.addressMode[1] = td.addressMode[2] = cudaAddressModeClamp;
    td.filterMode = cudaFilterModeLinear;
    td.readMode = volume.type() == ScalarType::Float32 ? cudaReadModeElementType : cudaReadModeNormalizedFloat;
    td.normalizedCoords = 0;
    VX_CUDA_CHECK(cudaCreateTextureObject(&m.tex, &res, &td, nullptr));
    m.counters.resize(2 * sizeof(unsigned long long));
}

CudaRenderer::~CudaRenderer() = default;

std::uint64_t CudaRenderer::deviceBytes() const {
    const Impl& m = *mImpl;
    std::uint64_t b = m.voxels.bytes() + m.volume->sizeBytes() + m.tf1d.bytes() + m.tf2d.bytes() + m.jitter.bytes() +
                      m.frames.bytes() + m.output.bytes();
    for (const auto& d : m.minMax) b += d.bytes();
    for (const auto& d : m.occupancy) b += d.bytes();
    for (const auto& d : m.minOpacity) b += d.bytes();
    return b;
}

void CudaRenderer::setPoisonOutput(bool on) { mImpl->poison = on; }

void CudaRenderer::render(const RenderOptions& o, const TransferFunction& tf, std::vector<float>& rgba,
                          GpuSampler sampler, GpuFrameTimes* times, RenderStats* stats) {
    Impl& m = *mImpl;
    const auto t0 = std::chrono::steady_clock::now();
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    const FrameParams fp = m.prepare(o, tf);
    m.frames.upload(&fp, 1);
    const std::size_t bytes = std::size_t(o.width) * std::size_t(o.height) * 4 * sizeof(float);
    m.output.resize(bytes);
    unsigned long long* ctr = nullptr;
    if (stats) {
        ctr = m.counters.get<unsigned long long>();
        VX_CUDA_CHECK(cudaMemset(ctr, 0, 2 * sizeof(unsigned long long)));
    }
    if (m.poison) VX_CUDA_CHECK(cudaMemset(m.output.get<void>(), 0xff, bytes));
    VX_CUDA_CHECK(cudaEventRecord(m.start));
    m.launch<false>(fp, 1, o.float64, sampler, ctr);
    VX_CUDA_CHECK(cudaEventRecord(m.stop));
    void* pinned = m.pinnedFor(bytes);
    VX_CUDA_CHECK(cudaMemcpy(pinned, m.output.get<void>(), bytes, cudaMemcpyDeviceToHost));
    rgba.resize(bytes / sizeof(float));
    std::memcpy(rgba.data(), pinned, bytes);
    float kernelMs = 0;
    VX_CUDA_CHECK(cudaEventElapsedTime(&kernelMs, m.start, m.stop));
    const double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (times) *times = {double(kernelMs), total};
    if (stats) {
        unsigned long long c[2];
        VX_CUDA_CHECK(cudaMemcpy(c, ctr, sizeof c, cudaMemcpyDeviceToHost));
        stats->samplesTaken = c[0];
        stats->samplesSkipped = c[1];
        stats->milliseconds = total;
    }
}

void CudaRenderer::renderBatch(const std::vector<RenderOptions>& frames, const TransferFunction& tf,
                               std::vector<std::vector<std::uint8_t>>& rgba8, GpuSampler sampler, GpuFrameTimes* times) {
    Impl& m = *mImpl;
    if (frames.empty()) {
        rgba8.clear();
        return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    std::vector<FrameParams> fps;
    fps.reserve(frames.size());
    for (const RenderOptions& o : frames) {
        fps.push_back(m.prepare(o, tf));
        const FrameParams& a = fps.front();
        const FrameParams& b = fps.back();
        if (b.width != a.width || b.height != a.height || b.mode != a.mode || b.preintegrate != a.preintegrate ||
            b.shade != a.shade || o.float64 != frames.front().float64 || o.skip != frames.front().skip)
            throw std::invalid_argument("The frames of a batch must share size, mode, shading, pre-integration, "
                                        "skipping and precision.");
    }
    m.frames.upload(fps.data(), fps.size());
    const std::size_t perFrame = std::size_t(fps[0].width) * std::size_t(fps[0].height) * 4;
    m.output.resize(perFrame * fps.size());
    if (m.poison) VX_CUDA_CHECK(cudaMemset(m.output.get<void>(), 0xff, perFrame * fps.size()));
    VX_CUDA_CHECK(cudaEventRecord(m.start));
    m.launch<true>(fps[0], int(fps.size()), frames.front().float64, sampler, nullptr);
    VX_CUDA_CHECK(cudaEventRecord(m.stop));
    auto* pinned = static_cast<std::uint8_t*>(m.pinnedFor(perFrame * fps.size()));
    VX_CUDA_CHECK(cudaMemcpy(pinned, m.output.get<void>(), perFrame * fps.size(), cudaMemcpyDeviceToHost));
    rgba8.resize(fps.size());
    for (std::size_t f = 0; f < fps.size(); ++f) rgba8[f].assign(pinned + f * perFrame, pinned + (f + 1) * perFrame);
    float kernelMs = 0;
    VX_CUDA_CHECK(cudaEventElapsedTime(&kernelMs, m.start, m.stop));
    if (times)
        *times = {double(kernelMs), std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()};
}

}  // namespace vx
