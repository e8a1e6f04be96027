#include "render_client.h"

#include <QMetaType>

#include "state/view_state.h"

namespace vx::viewer {

namespace {
/// How long the worker waits for a reply before it looks at new orders again, ms. Short, so a new
/// order is taken within a frame; the wait is in zmq_poll, not a spin.
constexpr int kPollMs = 5;

void registerTypes() {
    static const bool once = [] {
        qRegisterMetaType<std::vector<vx::net::SeriesSummary>>("std::vector<vx::net::SeriesSummary>");
        qRegisterMetaType<vx::net::VolumeMeta>("vx::net::VolumeMeta");
        qRegisterMetaType<vx::net::NavigationResult>("vx::net::NavigationResult");
        qRegisterMetaType<std::string>("std::string");
        qRegisterMetaType<std::shared_ptr<const vx::viewer::Frame>>("std::shared_ptr<const vx::viewer::Frame>");
        return true;
    }();
    (void)once;
}
}  // namespace

RenderClient::RenderClient(net::ClientOptions options, QObject* parent)
    : QObject(parent), mOptions(std::move(options)) {
    registerTypes();
    mThread = std::thread([this] { run(); });
}

RenderClient::~RenderClient() {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mStop = true;
    }
    mWake.notify_all();
    mThread.join();
}

void RenderClient::connectAndList() {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mTasks.push_back({Task::Kind::ConnectAndList, {}, 0, 0, 0});
    }
    mWake.notify_all();
}

void RenderClient::openSeries(const std::string& seriesId) {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mTasks.push_back({Task::Kind::Open, seriesId, 0, 0, 0});
    }
    mWake.notify_all();
}

void RenderClient::navigate(const std::string& seriesId, int label, int width, int height) {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mTasks.push_back({Task::Kind::Navigate, seriesId, label, width, height});
    }
    mWake.notify_all();
}

void RenderClient::requestFrame(FrameOrder order) {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        // A still is never replaced by an interactive order: it is what the user stopped at. An
        // interactive order after it means the user moved on, so it goes after the still.
        if (mPending && !mPending->request.interactive && order.request.interactive) {
            // Keep the still; the interactive order is stale by the time the still is done.
        } else {
            if (!mPending) ++mOutstanding;
            mPending = std::move(order);
        }
    }
    mWake.notify_all();
}

int RenderClient::framesOutstanding() const {
    std::lock_guard<std::mutex> lock(mMutex);
    return mOutstanding;
}

void RenderClient::run() {
    std::unique_ptr<net::Client> client;
    try {
        client = std::make_unique<net::Client>(mOptions);
    } catch (const std::exception& e) {
        emit failed(QString::fromStdString(std::string("cannot connect: ") + e.what()));
        return;
    }
    while (true) {
        std::optional<Task> task;
        {
            std::unique_lock<std::mutex> lock(mMutex);
            if (!mInFlight)
                mWake.wait(lock, [this] { return mStop || !mTasks.empty() || mPending.has_value(); });
            if (mStop) break;
            if (!mTasks.empty()) {
                task = mTasks.front();
                mTasks.pop_front();
            }
        }
        if (task) {
            handle(*client, *task);
            continue;
        }
        if (mInFlight)
            poll(*client);
        else
            sendNext(*client);
    }
}

void RenderClient::handle(net::Client& client, const Task& task) {
    try {
        switch (task.kind) {
            case Task::Kind::ConnectAndList: {
                const net::HelloInfo h = client.hello();
                mServerMinor = h.minor;
                QString devices;
                for (const auto& d : h.devices) devices += (devices.isEmpty() ? "" : ", ") + QString::fromStdString(d);
                emit connected(QString::fromStdString(h.server) + " (" + devices + ")");
                emit catalogReady(client.listSeries());
                break;
            }
            case Task::Kind::Open:
                emit volumeOpened(client.openVolume(task.seriesId, [this](double fraction, const std::string& stage) {
                    emit loadProgress(fraction, QString::fromStdString(stage));
                }));
                break;
            case Task::Kind::Navigate:
                // A frame in flight meanwhile is kept: the client library holds its reply.
                emit navigated(task.seriesId, task.label,
                               client.navigate(task.seriesId, task.label, task.width, task.height));
                break;
        }
    } catch (const std::exception& e) {
        emit failed(QString::fromStdString(e.what()));
    }
}

bool RenderClient::sendNext(net::Client& client) {
    FrameOrder order;
    {
        std::lock_guard<std::mutex> lock(mMutex);
        if (!mPending) return false;
        order = std::move(*mPending);
        mPending.reset();
    }
    try {
        if (order.tf) {
            // Every edit re-stores the frame's TF before the next frame.
            if (!mTfStored || order.tfVersion != mStoredTfVersion) {
                client.setTransferFunction(kFrameTfId, *order.tf);
                mStoredTfVersion = order.tfVersion;
                mTfStored = true;
            }
            order.request.tfId = kFrameTfId;
        } else {
            order.request.tfId = 0;
        }
        for (std::size_t i = 0; i < order.segmentTfs.size(); ++i) {
            if (i < mStoredSegmentTfs.size() && mStoredSegmentTfs[i] == order.segmentTfs[i])
                continue;
            client.setTransferFunction(kFirstSegmentTfId + std::uint32_t(i), order.segmentTfs[i]);
            if (i >= mStoredSegmentTfs.size()) mStoredSegmentTfs.resize(i + 1);
            mStoredSegmentTfs[i] = order.segmentTfs[i];
        }
        const auto sentAt = std::chrono::steady_clock::now();
        client.sendRender(order.request);
        mInFlight = InFlight{std::move(order), sentAt};
    } catch (const std::exception& e) {
        {
            std::lock_guard<std::mutex> lock(mMutex);
            --mOutstanding;
        }
        emit failed(QString::fromStdString(e.what()));
    }
    return true;
}

void RenderClient::poll(net::Client& client) {
    try {
        net::RenderResult r = client.receiveRender(kPollMs);
        InFlight done = std::move(*mInFlight);
        mInFlight.reset();
        {
            std::lock_guard<std::mutex> lock(mMutex);
            --mOutstanding;
        }
        if (r.superseded) return;
        auto frame = std::make_shared<Frame>();
        frame->sequence = done.order.sequence;
        frame->interactive = done.order.request.interactive;
        frame->width = r.width;
        frame->height = r.height;
        frame->step = done.order.request.step;
        frame->rgba8 = std::move(r.rgba8);
        frame->times = r.times;
        frame->latencyMs =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - done.sentAt).count();
        frame->device = r.device;
        emit frameReady(std::move(frame));
    } catch (const net::TimeoutError&) {
        const auto waited = std::chrono::steady_clock::now() - mInFlight->sentAt;
        if (waited > std::chrono::milliseconds(mOptions.timeoutMs)) {
            mInFlight.reset();
            {
                std::lock_guard<std::mutex> lock(mMutex);
                --mOutstanding;
            }
            emit failed(QString("no frame from the server within %1 s").arg(mOptions.timeoutMs / 1000.0));
        }
    } catch (const std::exception& e) {
        mInFlight.reset();
        {
            std::lock_guard<std::mutex> lock(mMutex);
            --mOutstanding;
        }
        emit failed(QString::fromStdString(e.what()));
    }
}

}  // namespace vx::viewer
