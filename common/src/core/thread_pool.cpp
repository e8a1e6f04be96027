#include "vx/core/thread_pool.h"

namespace vx {

ThreadPool::ThreadPool(int threads) {
    if (threads <= 0) threads = int(std::thread::hardware_concurrency());
    if (threads <= 0) threads = 1;
    for (int i = 1; i < threads; ++i) mWorkers.emplace_back([this] { workerLoop(); });
}

ThreadPool::~ThreadPool() {
    {
        std::lock_guard<std::mutex> lock(mMutex);
        mStop = true;
    }
    mWake.notify_all();
    for (std::thread& t : mWorkers) t.join();
}

void ThreadPool::runItems(std::unique_lock<std::mutex>& lock) {
    // Claims items one at a time under the lock and runs each unlocked.
    while (mNext < mCount) {
        const int item = mNext++;
        const std::function<void(int)>* fn = mFn;
        lock.unlock();
        (*fn)(item);
        lock.lock();
    }
}

void ThreadPool::workerLoop() {
    std::uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mMutex);
    for (;;) {
        mWake.wait(lock, [&] { return mStop || mGeneration != seen; });
        if (mStop) return;
        seen = mGeneration;
        ++mActive;
        runItems(lock);
        if (--mActive == 0) mDoneCv.notify_all();
    }
}

void ThreadPool::parallelFor(int count, const std::function<void(int)>& fn) {
    if (count <= 0) return;
    std::lock_guard<std::mutex> call(mCallMutex);
    std::unique_lock<std::mutex> lock(mMutex);
    mFn = &fn;
    mCount = count;
    mNext = 0;
    ++mGeneration;
    ++mActive;
    mWake.notify_all();
    runItems(lock);
    --mActive;
    // Wait until every worker that joined this generation has finished its last item.
    mDoneCv.wait(lock, [&] { return mActive == 0; });
    mFn = nullptr;
    mCount = 0;
}

}  // namespace vx
