#pragma once
// RenderClient: the viewer's one connection to a render server (DESIGN.md §7 "logic"). It owns a
// vx::net::Client on its own thread; the UI thread only queues orders and receives Qt signals
// (queued across threads), so no request ever blocks the UI. One frame is in flight at a time:
// while it renders, newer orders wait in a one-deep slot (an interactive order replaces an unsent
// interactive one; a still replaces anything unsent), so the server always gets the latest camera.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <QObject>
#include <QString>

#include "vx/net/client.h"
#include "vx/tf/transfer_function.h"

namespace vx::viewer {

/// One frame to render: the request (its tfId is filled in by the client) and the TF it needs.
struct FrameOrder {
    std::uint64_t sequence = 0;  ///< FrameSequencer::next()
    net::RenderRequest request;
    std::shared_ptr<const TransferFunction> tf;  ///< null: the server's default
    std::uint64_t tfVersion = 0;
    /// The segments' TFs the request names (segmentTfPlan): stored under kFirstSegmentTfId + i
    /// first, each only when it differs from what that id holds.
    std::vector<TransferFunction> segmentTfs;
};

/// A decoded frame, ready to show.
struct Frame {
    std::uint64_t sequence = 0;
    bool interactive = false;
    int width = 0, height = 0;
    float step = 0;
    std::vector<std::uint8_t> rgba8;  ///< W·H·4, row 0 at the top, RGB over black
    net::FrameTimes times;
    double latencyMs = 0;  ///< order sent → decoded, client clock
    std::string device;
};

class RenderClient : public QObject {
    Q_OBJECT
public:
    explicit RenderClient(net::ClientOptions options, QObject* parent = nullptr);
    ~RenderClient() override;  ///< stops the thread (after the call in progress, if any)
    RenderClient(const RenderClient&) = delete;
    RenderClient& operator=(const RenderClient&) = delete;

    /// Hello, then the catalog: connected() then catalogReady().
    void connectAndList();
    /// loadProgress() while the server loads it (none when it is resident), then volumeOpened()
    /// once the series is resident on the server (its meta carries the value histogram), or failed().
    void openSeries(const std::string& seriesId);
    void requestFrame(FrameOrder order);
    /// One-click navigation computed by the server (Navigate, protocol 1.3): navigated() with its
    /// answer, or failed(). Only for a server whose serverMinor() passes serverNavigates().
    void navigate(const std::string& seriesId, int label, int width, int height);
    /// Frames ordered but not yet answered (sent or waiting), for tests and the status bar.
    int framesOutstanding() const;
    /// HelloReply.minor of the server, known from connected() on; −1 before.
    int serverMinor() const { return mServerMinor.load(); }

signals:
    void connected(QString serverDescription);
    void catalogReady(std::vector<vx::net::SeriesSummary> series);
    /// The load of the series being opened: `fraction` 0 … 1 (never decreasing), `stage` for a person.
    void loadProgress(double fraction, QString stage);
    void volumeOpened(vx::net::VolumeMeta meta);
    /// The server's answer to navigate() for `label` of series `seriesId`.
    void navigated(std::string seriesId, int label, vx::net::NavigationResult result);
    void frameReady(std::shared_ptr<const vx::viewer::Frame> frame);
    /// A request failed; `what` is a sentence for the status bar or the script's error.
    void failed(QString what);

private:
    struct Task {
        enum class Kind { ConnectAndList, Open, Navigate } kind;
        std::string seriesId;
        int label = 0, width = 0, height = 0;  ///< Navigate
    };
    void run();
    void handle(net::Client& client, const Task& task);
    bool sendNext(net::Client& client);
    void poll(net::Client& client);

    net::ClientOptions mOptions;
    mutable std::mutex mMutex;
    std::condition_variable mWake;
    std::deque<Task> mTasks;
    std::optional<FrameOrder> mPending;  ///< the next frame to send
    bool mStop = false;
    int mOutstanding = 0;
    std::atomic<int> mServerMinor{-1};

    // Worker-thread state.
    struct InFlight {
        FrameOrder order;
        std::chrono::steady_clock::time_point sentAt;
    };
    std::optional<InFlight> mInFlight;
    std::uint64_t mStoredTfVersion = 0;
    bool mTfStored = false;
    std::vector<TransferFunction> mStoredSegmentTfs;  ///< what kFirstSegmentTfId + i holds
    std::thread mThread;  ///< last: starts after every member above exists
};

}  // namespace vx::viewer
