#pragma once
// The interactive-versus-still policy (TR §6.1, DESIGN.md §7), plain C++ so it is tested without Qt:
// while the user drags, interactive frames whose size and step are chosen from the measured latency
// to stay under the GOLD budget (67 ms); when the user stops, one still frame at full size, lossless.
// Also the guard that keeps stale frames off the screen and the status bar's statistics.
#include <chrono>
#include <cstdint>
#include <deque>

namespace vx::viewer {

/// The GOLD and SILVER latency marks of the TR's clinician study, ms.
inline constexpr double kGoldMs = 67.0;
inline constexpr double kSilverMs = 100.0;

struct InteractiveChoice {
    int width = 0, height = 0;
    float step = 1.0f;  ///< voxels
};

/// Chooses each interactive frame's size and step so that its latency stays under `targetMs`.
/// Model: latency ≈ k · pixels / step (a ray caster's work), k measured from each frame
/// (exponential average, so one slow frame does not collapse the size). The side scale is kept in
/// [kMinScale, 1]; only when even the smallest size is too slow does the step grow (to kMaxStep).
class InteractivePolicy {
public:
    static constexpr double kMinScale = 0.125;  ///< of the view's side: 512 → 64 pixels
    static constexpr float kMinStep = 1.0f;     ///< voxels; the TR's Δ
    static constexpr float kMaxStep = 4.0f;
    static constexpr double kHeadroom = 0.8;    ///< aim at 80 % of the target (latency jitters)

    explicit InteractivePolicy(double targetMs = kGoldMs) : mTargetMs(targetMs) {}

    InteractiveChoice choose(int fullWidth, int fullHeight) const;
    /// One interactive frame of `choice` took `latencyMs` from request to decoded image.
    void record(const InteractiveChoice& choice, double latencyMs);
    bool measured() const { return mCostMsPerSample > 0; }
    double costMsPerSample() const { return mCostMsPerSample; }

private:
    double mTargetMs;
    double mCostMsPerSample = 0;  ///< k: ms per (pixel / step); 0 before the first frame
};

/// Hands out increasing sequence numbers for requested frames and lets a frame through only when it
/// is newer than the one on screen: a late interactive frame never replaces a newer image.
class FrameSequencer {
public:
    std::uint64_t next() { return ++mIssued; }
    std::uint64_t lastIssued() const { return mIssued; }
    std::uint64_t lastShown() const { return mShown; }
    /// True (and remembered as shown) when `sequence` is newer than what is shown.
    bool accept(std::uint64_t sequence) {
        if (sequence <= mShown) return false;
        mShown = sequence;
        return true;
    }

private:
    std::uint64_t mIssued = 0, mShown = 0;
};

/// Latency, frames per second and the GOLD/SILVER shares over the recent frames.
class FrameStats {
public:
    using Clock = std::chrono::steady_clock;
    static constexpr std::size_t kWindow = 200;  ///< frames kept for the shares

    void record(double latencyMs, Clock::time_point at = Clock::now());
    std::size_t count() const { return mFrames.size(); }
    double lastLatencyMs() const { return mFrames.empty() ? 0 : mFrames.back().latencyMs; }
    /// Frames shown per second over the last two seconds before `now` (0 with fewer than 2).
    double framesPerSecond(Clock::time_point now = Clock::now()) const;
    double shareUnder(double ms) const;  ///< in [0, 1]

private:
    struct Sample {
        double latencyMs;
        Clock::time_point at;
    };
    std::deque<Sample> mFrames;
};

}  // namespace vx::viewer
