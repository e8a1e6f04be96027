#pragma once
// The render server (DESIGN.md §5, TR §5.4): a frontend thread owning the ROUTER socket, one device
// thread per device (each GPU, and the CPU), an encoder pool, all talking by inproc messages
// (STYLE.md G12). `voxcast serve` is a thin wrapper around this class; the tests run it in-process.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vx::server {

enum class DeviceKind { Cpu, Cuda };

struct DeviceSpec {
    DeviceKind kind = DeviceKind::Cpu;
    int index = 0;                  ///< CUDA device index
    /// Volume-cache budget of this device, bytes; 0: ServerConfig::cacheBudgetBytes, else (CPU)
    /// half the machine's memory or (CUDA) 80% of the GPU's free memory at start.
    std::uint64_t budgetBytes = 0;
    int threads = 0;                ///< CPU device: render threads (0: all cores)
    std::string name;               ///< "cpu0", "cuda0"; empty: derived from kind and index
};

/// "cpu,cuda:0,cuda:1" → specs. Throws std::invalid_argument for anything else.
std::vector<DeviceSpec> parseDeviceList(const std::string& text);

/// CUDA devices' empty-space skipping: the kernels' GpuSkipScheme (cuda_renderer.h), named here so
/// that the server's API does not carry the kernels' headers.
enum class GpuSkip { Fused, BreadthFirst, Runs };

/// "fused", "breadth-first" or "runs" → the scheme. Throws std::invalid_argument for anything else.
GpuSkip parseGpuSkip(const std::string& name);

struct ServerConfig {
    /// Endpoints to bind: tcp://HOST:PORT (port 0 or * picks a free one; see Server::endpoints())
    /// or ipc://PATH.
    std::vector<std::string> listen;
    std::filesystem::path dataDir;   ///< the catalog: scanned once at start
    std::vector<DeviceSpec> devices; ///< empty: the CPU plus every GPU found
    int maxImageSide = 4096;         ///< pixels, ≤ vx::kMaxImageSide
    std::uint64_t cacheBudgetBytes = 0;  ///< default per-device budget (0: see DeviceSpec)
    double sessionTimeoutS = 60;     ///< a session silent this long is freed
    int encoderThreads = 2;
    /// Threads each encoder gives one frame's JPEG strips (Render.jpeg_strips), itself included:
    /// strips cut a lone client's encode time, not the pool's throughput. 1: strips one by one.
    int jpegStripThreads = 4;
    /// CUDA devices: the skipping scheme and the pieces per ray of a lone frame
    /// (CudaRenderer::setSkipScheme / setRaySegments). Breadth-first with pieces chosen by the
    /// launch (raySegmentsFor): measured fastest for one client and for batches of 8 (docs/BENCHMARKS.md,
    /// fifth session; against the runs scheme, eighth session; by rays, not frames, fourteenth
    /// session; a lone frame's by its TF, fifteenth session).
    GpuSkip gpuSkip = GpuSkip::BreadthFirst;
    int gpuRaySegments = 0;
    /// CUDA devices: the kernels write each frame straight into pinned host memory
    /// (CudaRenderer::setReadBack(GpuReadBack::Mapped)) instead of a read-back after the launch:
    /// the same kernel time, no read-back (docs/BENCHMARKS.md, fourteenth session).
    bool gpuMappedImages = true;
    /// CUDA devices: the hardware sampler's TF tables as half-float textures
    /// (CudaRenderer::setTablePrecision(GpuTablePrecision::Half)): fetched 2.5–3.9× faster than
    /// float4, 1–5 % off a frame, within 0.0028 of the float tables' image (docs/BENCHMARKS.md,
    /// sixteenth session; CudaParity.HardwareSamplerStaysWithinItsMeasuredBound).
    bool gpuHalfTables = true;
    /// CUDA devices: the most queued frames of one series and configuration rendered in one launch
    /// (1 … 64). More frames per launch cost less each (docs/BENCHMARKS.md: 8 against 32 per
    /// launch) but hold the first frame of the launch back for the whole launch.
    int gpuMaxBatch = 8;
    /// CUDA devices: the most series whose batches one dispatch holds (1 … 16), each launched on
    /// its series' own stream so that they run side by side on the GPU and fill each other's
    /// tails; 1: one launch at a time.
    int gpuConcurrentSeries = 4;
    /// CUDA devices: the most transfer functions among the frames of one launch (1 …
    /// CudaRenderer::kMaxTfsPerBatch, 4), each frame with its TF's tables; 1: one TF a launch.
    int gpuTfsPerLaunch = 4;
    /// CurveZMQ: the server's secret key (Z85); empty: plain TCP, allowed on loopback and ipc only.
    std::string curveSecretKey;
    std::vector<std::string> curveAllowedClients;  ///< Z85 public keys the ZAP handler accepts
    bool allowInsecureRemote = false;  ///< plain TCP on a non-loopback address (--insecure)
    /// --log-commands: every request of every connection appended to a file in this folder
    /// (docs/REPLAY.md); empty: no command log.
    std::filesystem::path commandLogDir;
    /// One line per event (sessions, loads, evictions, errors); null: stderr with a timestamp.
    std::function<void(const std::string&)> log;
    /// Tests: a device thread sleeps this long before each render batch, ms, so that requests
    /// queue up deterministically (coalescing tests on a fast machine). 0 in production.
    int testRenderDelayMs = 0;
};

/// Figures for tests and `Stats` (a snapshot; the frontend publishes it after every event).
class Server {
public:
    /// Scans the catalog, binds the endpoints and starts the threads. Throws std::invalid_argument
    /// (bad configuration) or std::runtime_error (a bind or device failure).
    explicit Server(ServerConfig config);
    /// Stops and joins every thread.
    ~Server();
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    /// The endpoints actually bound (with the chosen port for tcp port 0).
    const std::vector<std::string>& endpoints() const;
    /// Series in the catalog.
    std::size_t catalogSize() const;
    /// Stops accepting requests, finishes nothing queued, joins the threads. Idempotent; callable
    /// from any thread (it uses its own socket).
    void stop();

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vx::server
