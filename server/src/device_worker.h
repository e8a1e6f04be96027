#pragma once
// One device thread (DESIGN.md §5 "Threads"): the only thread that touches its device. It holds that
// device's volume cache (the volumes and their renderers), takes work from the frontend when it says
// Ready, and hands rendered frames to the encoder pool.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "vx/server/server.h"
#include "vx/volume/volume.h"

namespace vx::server {

struct DeviceWorkerConfig {
    int index = 0;
    DeviceSpec spec;
    std::string name;
    std::string workEndpoint;                  ///< PULL: DeviceWork from the frontend
    std::string eventEndpoint;                 ///< PUSH: Events to the frontend
    std::vector<std::string> encoderEndpoints; ///< PUSH: EncodeJobs, round-robin over the pool
    int testRenderDelayMs = 0;
    GpuSkip gpuSkip = GpuSkip::BreadthFirst;  ///< ServerConfig::gpuSkip
    int gpuRaySegments = 0;       ///< ServerConfig::gpuRaySegments
    bool gpuMappedImages = true;  ///< ServerConfig::gpuMappedImages
    bool gpuHalfTables = true;    ///< ServerConfig::gpuHalfTables
    std::function<void(const std::string&)> log;
};

/// Which of a load's progress reports go to the frontend: the first, the last (fraction 1), and
/// between them at most one every `minInterval`, each at least `minGain` past the one before, so a
/// 2000-slice series sends tens of messages, not thousands.
class ProgressThrottle {
public:
    using Clock = std::chrono::steady_clock;
    explicit ProgressThrottle(Clock::duration minInterval = std::chrono::milliseconds(50), double minGain = 0.01)
        : mMinInterval(minInterval), mMinGain(minGain) {}
    /// True when the report of `fraction` at `now` is to be sent (and is then the last one sent).
    bool pass(double fraction, Clock::time_point now) {
        const bool pass = !mSent || fraction >= 1.0 ||
                          (now - mLastTime >= mMinInterval && fraction >= mLastFraction + mMinGain);
        if (pass) {
            mSent = true;
            mLastTime = now;
            mLastFraction = fraction;
        }
        return pass;
    }

private:
    Clock::duration mMinInterval;
    double mMinGain;
    bool mSent = false;
    Clock::time_point mLastTime{};
    double mLastFraction = 0;
};

/// The share of a load's progress that reading the files takes; preparing the device the rest.
inline constexpr double kReadShareOfLoad = 0.9;

/// Runs the device loop until the context terminates. `ready` is set once its sockets are connected.
void runDeviceWorker(zmq::context_t& ctx, DeviceWorkerConfig config);

/// Renders per batch the frontend gives this device (a GPU fills better with several frames at once, up to
/// `gpuMaxBatch`; the CPU renders one at a time with all its cores).
int deviceMaxBatch(const DeviceSpec& spec, int gpuMaxBatch);
/// Series whose batches one dispatch may hold (GPU: `gpuConcurrentSeries`, side by side; CPU: 1).
int deviceMaxSeries(const DeviceSpec& spec, int gpuConcurrentSeries);

/// Bytes a series of `voxelBytes` with a label map of `labelVoxels` voxels and `labelBytes` bytes
/// (0: none) occupies on such a device (the placement's estimate before it is loaded; the CPU's
/// figure after): the CPU keeps the grid plus its skip pyramid, a GPU a linear copy and a texture;
/// with labels, one segment index per voxel and the segments present per brick, and on the CPU
/// the label map itself (kept in host memory for navigation); on the CPU, an int16 grid's
/// gradient volume for shaded frames (kernels/cpu/gradient_volume.h).
std::uint64_t estimateDeviceBytes(const DeviceSpec& spec, ScalarType type, std::uint64_t voxelBytes,
                                  std::uint64_t labelVoxels = 0, std::uint64_t labelBytes = 0);

}  // namespace vx::server
