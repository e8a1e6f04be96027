#include "frame_policy.h"

#include <algorithm>
#include <cmath>

namespace vx::viewer {

InteractiveChoice InteractivePolicy::choose(int fullWidth, int fullHeight) const {
    double scale = 0.5;  // before anything is measured: a quarter of the pixels
    float step = kMinStep;
    const double fullPixels = double(fullWidth) * double(fullHeight);
    if (measured() && fullPixels > 0) {
        const double budgetMs = mTargetMs * kHeadroom;
        const double pixelsAtMinStep = budgetMs * kMinStep / mCostMsPerSample;
        scale = std::clamp(std::sqrt(pixelsAtMinStep / fullPixels), kMinScale, 1.0);
        if (scale == kMinScale) {
            const double smallest = fullPixels * kMinScale * kMinScale;
            step = std::clamp(float(mCostMsPerSample * smallest / budgetMs), kMinStep, kMaxStep);
        }
    }
    InteractiveChoice c;
    c.width = std::max(8, int(std::lround(fullWidth * scale)));
    c.height = std::max(8, int(std::lround(fullHeight * scale)));
    c.step = step;
    return c;
}

void InteractivePolicy::record(const InteractiveChoice& choice, double latencyMs) {
    const double samples = double(choice.width) * double(choice.height) / double(choice.step);
    if (!(samples > 0) || !(latencyMs >= 0)) return;
    const double k = std::max(latencyMs, 0.01) / samples;
    // Half-life of one frame: quick to follow a change of scene, steady against a single outlier.
    mCostMsPerSample = measured() ? 0.5 * mCostMsPerSample + 0.5 * k : k;
}

void FrameStats::record(double latencyMs, Clock::time_point at) {
    mFrames.push_back({latencyMs, at});
    while (mFrames.size() > kWindow) mFrames.pop_front();
}

double FrameStats::framesPerSecond(Clock::time_point now) const {
    const auto window = std::chrono::seconds(2);
    int n = 0;
    Clock::time_point first = now;
    for (auto it = mFrames.rbegin(); it != mFrames.rend() && now - it->at <= window; ++it) {
        ++n;
        first = it->at;
    }
    if (n < 2) return 0;
    const double span = std::chrono::duration<double>(now - first).count();
    return span > 0 ? double(n - 1) / span : 0;
}

double FrameStats::shareUnder(double ms) const {
    if (mFrames.empty()) return 0;
    const auto n = std::count_if(mFrames.begin(), mFrames.end(), [ms](const Sample& s) { return s.latencyMs < ms; });
    return double(n) / double(mFrames.size());
}

}  // namespace vx::viewer
