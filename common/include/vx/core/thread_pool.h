#pragma once
/// @file thread_pool.h
/// A small fixed thread pool with a blocking parallelFor (the CPU renderer's tiles, the JPEG
/// strips of the server's encoders and of the client). Work items are claimed one at a time, so
/// which thread runs an item varies; results must not depend on it (each item writes only its own
/// output). Host only.

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace vx {

class ThreadPool {
public:
    /// `threads` ≤ 0: all hardware threads. The calling thread is one of them.
    explicit ThreadPool(int threads);
    ~ThreadPool();
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    /// Runs fn(0) … fn(count − 1) across the pool and returns when all are done. fn must not throw.
    /// Calls from several threads are served one after the other.
    void parallelFor(int count, const std::function<void(int)>& fn);
    int size() const { return int(mWorkers.size()) + 1; }

private:
    void workerLoop();
    void runItems(std::unique_lock<std::mutex>& lock);

    std::vector<std::thread> mWorkers;
    std::mutex mCallMutex;  // one parallelFor at a time: the fields below describe one call
    std::mutex mMutex;
    std::condition_variable mWake, mDoneCv;
    const std::function<void(int)>* mFn = nullptr;
    int mCount = 0;
    int mNext = 0;
    int mActive = 0;
    std::uint64_t mGeneration = 0;
    bool mStop = false;
};

}  // namespace vx
