#include "device_worker.h"

#include <algorithm>
#include <map>
#include <memory>
#include <optional>

#include "messages.h"
#include "vx/kernels/cuda_renderer.h"

namespace vx::server {

namespace {

/// A series resident on the device: the host volume (renderers read it, and a GPU renderer's
/// upload needs it to outlive the renderer), its label map when it has one (the renderers hold
/// their own segment indices; navigation reads the labels themselves) and its renderer.
struct Resident {
    Volume volume;
    std::optional<Volume> labels;
    std::unique_ptr<CpuRenderer> cpu;
    std::unique_ptr<CudaRenderer> cuda;
    std::uint64_t bytes = 0;
};

}  // namespace

void deviceLoop(zmq::context_t& ctx, DeviceWorkerConfig& cfg);

namespace {

/// The frame's segment TFs as the renderers take them: copies of the stored objects, made only now
/// so that a queued frame holds pointers.
void fillSegmentTfs(RenderJob& j) {
    j.options.segmentTfs.clear();
    for (const auto& [label, tf] : j.segmentTfs) j.options.segmentTfs.push_back(SegmentTf{label, *tf});
}

/// Adds one renderer call's times to `acc` (GPU calls: `t`, with the frames' sampler).
void addLaunch(RenderTimes& acc, double renderMs, const GpuFrameTimes* t = nullptr, std::size_t frames = 0,
               bool exact = false) {
    ++acc.launches;
    acc.renderMs += renderMs;
    if (!t) return;
    acc.kernelMs += t->kernelMs;
    acc.prepareMs += t->prepareMs;
    if (exact) acc.exactFrames += frames;
}

/// The Navigation reply of a navigateToSegment result.
void fillNavigation(voxcast::v1::Navigation& out, const Navigation& n) {
    out.set_label(std::uint32_t(n.label));
    for (int i = 0; i < 16; ++i) out.add_projection(n.projection.m[i / 4][i % 4]);
    for (const Vec4d& p : n.clipPlanes) {
        voxcast::v1::Plane& q = *out.add_clip_planes();
        q.set_a(p.x);
        q.set_b(p.y);
        q.set_c(p.z);
        q.set_d(p.w);
    }
    out.set_azimuth_deg(n.azimuthDeg);
    out.set_elevation_deg(n.elevationDeg);
    out.set_occlusion_mm(n.chosen.occlusion);
    for (int k = 0; k < 3; ++k) {
        out.add_position(n.camera.position[k]);
        out.add_focal_point(n.camera.focalPoint[k]);
        out.add_view_up(n.camera.viewUp[k]);
    }
    out.set_view_angle_deg(n.camera.viewAngleDeg);
    out.set_clipping_near(n.camera.clippingNear);
    out.set_clipping_far(n.camera.clippingFar);
}

/// The batches of several series side by side: CudaRenderer::submitBatch on each (each on its
/// series' stream), then finishBatch on each in order, so the GPU runs them together while the
/// host collects the first. Each frame's render time is its batch's, submit to images, as each
/// waited for all of its batch. Two batches of one renderer (not sent by the frontend, but
/// allowed) run one after the other.
template <class SendError>
void renderGpuBatches(const std::vector<std::pair<Resident*, RenderBatch*>>& work, const DeviceWorkerConfig& cfg,
                      zmq::socket_t& encode, const SendError& sendError, RenderTimes& times) {
    struct Submitted {
        Resident* resident;
        RenderBatch* jobs;
        Clock::time_point start;
        bool exact;
    };
    std::vector<Submitted> pending;
    auto finish = [&](const Submitted& s) {
        std::vector<std::vector<std::uint8_t>> out;
        GpuFrameTimes t;
        try {
            s.resident->cuda->finishBatch(out, &t);
        } catch (const std::exception& ex) {
            for (const auto& j : *s.jobs)
                sendError(j.to, voxcast::v1::ERROR_INTERNAL, std::string("The render failed: ") + ex.what());
            return;
        }
        const double renderMs = msBetween(s.start, Clock::now());
        addLaunch(times, renderMs, &t, s.jobs->size(), s.exact);
        for (std::size_t i = 0; i < s.jobs->size(); ++i) {
            RenderJob& j = (*s.jobs)[i];
            EncodeJob e;
            e.device = cfg.index;
            e.deviceName = cfg.name;
            e.queueMs = msBetween(j.to.arrived, s.start);
            e.renderMs = renderMs;
            e.rgba8 = std::move(out[i]);
            e.job = std::move(j);
            sendObject(encode, std::move(e));
        }
    };
    auto finishAll = [&] {
        for (const Submitted& s : pending) finish(s);
        pending.clear();
    };
    for (const auto& [resident, jobs] : work) {
        if (std::any_of(pending.begin(), pending.end(), [&](const Submitted& s) { return s.resident == resident; }))
            finishAll();
        std::vector<RenderOptions> frames;
        std::vector<const TransferFunction*> tfs;
        for (auto& j : *jobs) {
            fillSegmentTfs(j);
            frames.push_back(j.options);
            tfs.push_back(j.tf.get());
        }
        const Submitted s{resident, jobs, Clock::now(), !jobs->front().hardwareSampler};
        try {
            resident->cuda->submitBatch(frames, tfs, s.exact ? GpuSampler::Software : GpuSampler::Hardware);
        } catch (const std::exception& ex) {
            for (const auto& j : *jobs)
                sendError(j.to, voxcast::v1::ERROR_INTERNAL, std::string("The render failed: ") + ex.what());
            continue;
        }
        pending.push_back(s);
    }
    finishAll();
}

}  // namespace

int deviceMaxBatch(const DeviceSpec& spec, int gpuMaxBatch) {
    // A 512² frame fills a few % of an H100: several frames of one series go in one launch.
    return spec.kind == DeviceKind::Cuda ? gpuMaxBatch : 1;
}

int deviceMaxSeries(const DeviceSpec& spec, int gpuConcurrentSeries) {
    return spec.kind == DeviceKind::Cuda ? gpuConcurrentSeries : 1;
}

std::uint64_t estimateDeviceBytes(const DeviceSpec& spec, ScalarType type, std::uint64_t voxelBytes,
                                  std::uint64_t labelVoxels, std::uint64_t labelBytes) {
    // The skip pyramid's 8³ bricks add 2 values per 512 voxels; tables add ~1 MiB. Labels: a
    // 1-byte segment index per voxel; per 8³ brick a 32-byte segment mask on the CPU, a class
    // byte and a float on the GPU (the GPU's masks stay on the host). The label map itself (kept
    // for navigation) lives in host memory: the CPU's budget, not a GPU's (nor does the CT's
    // host copy count there). A GPU renderer keeps the tables of 2 · kMaxTfsPerBatch TFs, each
    // ≈ 8.2 MiB (the 512² pre-integrated table and its texture, the 1D table and its texture)
    // plus its classification, a byte and a float per 8³ brick (≤ voxelBytes / 128 with both levels).
    // Its per-launch buffers (up to 52 B a ray of a breadth-first launch, none where the integration
    // kernel runs the skip passes, and the frames' output where it
    // is read back rather than mapped, gpuMappedImages) depend on
    // the frames asked for, not the series: the device reports them as they grow (Ready::grown).
    const std::uint64_t tables = std::uint64_t(1) << 20;
    if (spec.kind == DeviceKind::Cuda) {
        const std::uint64_t tfTables =
            2 * CudaRenderer::kMaxTfsPerBatch * ((std::uint64_t(33) << 18) + voxelBytes / 128);
        return voxelBytes * 2 + voxelBytes / 64 + tfTables + labelVoxels + labelVoxels / 64;
    }
    // The CPU's gradient volume of an int16 grid: 8 bytes a voxel, built at the first shaded frame.
    const std::uint64_t gradient = type == ScalarType::Int16 ? voxelBytes * 4 : 0;
    return voxelBytes + voxelBytes / 64 + tables + gradient + labelVoxels + labelVoxels / 16 + labelBytes;
}

void runDeviceWorker(zmq::context_t& ctx, DeviceWorkerConfig cfg) {
    try {
        deviceLoop(ctx, cfg);
    } catch (const zmq::error_t&) {
        // ETERM: the server stopped (possibly before this thread had its sockets).
    }
}

void deviceLoop(zmq::context_t& ctx, DeviceWorkerConfig& cfg) {
    zmq::socket_t work(ctx, zmq::socket_type::pull);
    zmq::socket_t events(ctx, zmq::socket_type::push);
    zmq::socket_t encode(ctx, zmq::socket_type::push);
    for (auto* s : {&work, &events, &encode}) s->set(zmq::sockopt::linger, 0);
    work.connect(cfg.workEndpoint);
    events.connect(cfg.eventEndpoint);
    for (const auto& e : cfg.encoderEndpoints) encode.connect(e);
    std::map<std::string, std::unique_ptr<Resident>> cache;
    auto sendEvent = [&](auto&& body) { sendObject(events, Event{std::forward<decltype(body)>(body)}); };
    auto sendError = [&](const ReplyTo& to, voxcast::v1::ErrorCode code, const std::string& message) {
        Outgoing o;
        o.to = to;
        o.reply.set_request_id(to.requestId);
        o.reply.mutable_error()->set_code(code);
        o.reply.mutable_error()->set_message(message);
        sendEvent(std::move(o));
    };

    // Frames one at a time: the CPU's, and the GPU's float frames (CODEC_RAW_FLOAT).
    auto renderOneByOne = [&](Resident& r, RenderBatch& jobs, RenderTimes& times) {
        for (auto& j : jobs) {
            EncodeJob e;
            e.device = cfg.index;
            e.deviceName = cfg.name;
            const auto start = Clock::now();
            e.queueMs = msBetween(j.to.arrived, start);
            GpuFrameTimes t;
            try {
                fillSegmentTfs(j);
                if (r.cuda) {
                    r.cuda->render(j.options, *j.tf, e.rgba,
                                   j.hardwareSampler ? GpuSampler::Hardware : GpuSampler::Software, &t);
                } else {
                    RenderStats stats;
                    r.cpu->render(j.options, *j.tf, e.rgba, &stats);
                    e.samples = stats.samplesTaken;
                }
            } catch (const std::invalid_argument& ex) {
                sendError(j.to, voxcast::v1::ERROR_INVALID_ARGUMENT, ex.what());
                continue;
            } catch (const std::exception& ex) {
                sendError(j.to, voxcast::v1::ERROR_INTERNAL, std::string("The render failed: ") + ex.what());
                continue;
            }
            e.renderMs = msBetween(start, Clock::now());
            addLaunch(times, e.renderMs, r.cuda ? &t : nullptr, 1, !j.hardwareSampler);
            e.job = std::move(j);
            sendObject(encode, std::move(e));
        }
    };

    try {
        sendEvent(Ready{cfg.index, {}, {}});
        while (true) {
            zmq::message_t m;
            if (!work.recv(m, zmq::recv_flags::none)) continue;
            DeviceWork w = unpackObject<DeviceWork>(m);
            RenderTimes times;  // of the renders of this work
            std::vector<std::pair<std::string, std::uint64_t>> grown;  // Ready::grown
            if (auto* load = std::get_if<LoadJob>(&w.work)) {
                LoadDone done;
                done.device = cfg.index;
                done.seriesId = load->entry->id;
                for (const auto& id : load->evict)
                    if (cache.erase(id)) done.evicted.push_back(id);
                const auto t0 = Clock::now();
                ProgressThrottle throttle;
                auto progress = [&](double fraction, const std::string& stage) {
                    fraction = std::clamp(fraction, 0.0, 1.0);
                    if (throttle.pass(fraction, Clock::now()))
                        sendEvent(LoadProgressed{cfg.index, done.seriesId, fraction, stage});
                };
                try {
                    auto r = std::make_unique<Resident>();
                    LoadCallbacks callbacks;
                    // The loader's 1 is not the end: the device's copy is still to be made.
                    callbacks.progress = [&](double fraction, const std::string& stage) {
                        progress(std::min(fraction, 1.0) * kReadShareOfLoad, stage);
                    };
                    LoadedSeries loaded = Catalog::load(*load->entry, callbacks);
                    r->volume = std::move(loaded.volume);
                    if (loaded.labels && load->wantSegments)
                        done.segments = std::make_shared<const std::vector<SegmentStats>>(
                            Catalog::segments(*load->entry, loaded));
                    progress(kReadShareOfLoad, "preparing " + cfg.name);
                    if (cfg.spec.kind == DeviceKind::Cuda) {
                        r->cuda = std::make_unique<CudaRenderer>(r->volume, cfg.spec.index);
                        r->cuda->setSkipScheme(cfg.gpuSkip == GpuSkip::Runs           ? GpuSkipScheme::Runs
                                               : cfg.gpuSkip == GpuSkip::BreadthFirst ? GpuSkipScheme::BreadthFirst
                                                                                      : GpuSkipScheme::Fused);
                        r->cuda->setRaySegments(cfg.gpuRaySegments);
                        r->cuda->setReadBack(cfg.gpuMappedImages ? GpuReadBack::Mapped : GpuReadBack::Copy);
                        r->cuda->setTablePrecision(cfg.gpuHalfTables ? GpuTablePrecision::Half : GpuTablePrecision::Float);
                        if (loaded.labels) r->cuda->setLabels(*loaded.labels);
                        // What it holds now, or what it will hold once its TF tables are built.
                        r->bytes = std::max(r->cuda->deviceBytes(),
                                            estimateDeviceBytes(cfg.spec, r->volume.type(), r->volume.sizeBytes(),
                                                                loaded.labels ? loaded.labels->voxelCount() : 0));
                    } else {
                        r->cpu = std::make_unique<CpuRenderer>(r->volume, cfg.spec.threads);
                        if (loaded.labels) r->cpu->setLabels(*loaded.labels);
                        r->bytes = estimateDeviceBytes(cfg.spec, r->volume.type(), r->volume.sizeBytes(),
                                                       loaded.labels ? loaded.labels->voxelCount() : 0,
                                                       loaded.labels ? loaded.labels->sizeBytes() : 0);
                    }
                    r->labels = std::move(loaded.labels);
                    done.bytes = r->bytes;
                    done.ok = true;
                    progress(1.0, "loaded on " + cfg.name);
                    cache[done.seriesId] = std::move(r);
                    cfg.log(cfg.name + ": loaded " + done.seriesId + " (" +
                            std::to_string(done.bytes >> 20) + " MiB) in " +
                            std::to_string(int(msBetween(t0, Clock::now()))) + " ms");
                } catch (const std::exception& e) {
                    done.error = e.what();
                }
                sendEvent(std::move(done));
            } else if (auto* nav = std::get_if<NavigateJob>(&w.work)) {
                const auto it = cache.find(nav->seriesId);
                if (it == cache.end()) {
                    sendError(nav->to, voxcast::v1::ERROR_INTERNAL,
                              "The series is not resident on " + cfg.name + " (a placement bug).");
                } else if (!it->second->labels) {
                    sendError(nav->to, voxcast::v1::ERROR_INTERNAL,
                              "The series' label map is not resident on " + cfg.name + ".");
                } else {
                    try {
                        const Resident& r = *it->second;
                        const Navigation n = navigateToSegment(*r.labels, nav->target, nav->options, &r.volume);
                        Outgoing o;
                        o.to = nav->to;
                        o.reply.set_request_id(nav->to.requestId);
                        fillNavigation(*o.reply.mutable_navigation(), n);
                        sendEvent(std::move(o));
                    } catch (const std::invalid_argument& ex) {
                        sendError(nav->to, voxcast::v1::ERROR_INVALID_ARGUMENT,
                                  std::string("The navigation failed: ") + ex.what());
                    } catch (const std::exception& ex) {
                        sendError(nav->to, voxcast::v1::ERROR_INTERNAL,
                                  std::string("The navigation failed: ") + ex.what());
                    }
                }
            } else {
                auto& batches = std::get<std::vector<RenderBatch>>(w.work);
                if (cfg.testRenderDelayMs > 0)
                    std::this_thread::sleep_for(std::chrono::milliseconds(cfg.testRenderDelayMs));
                std::vector<std::pair<Resident*, RenderBatch*>> gpuBatches;  // rendered side by side, last
                for (RenderBatch& jobs : batches) {
                    const auto it = cache.find(jobs.front().seriesId);
                    if (it == cache.end()) {
                        for (auto& j : jobs)
                            sendError(j.to, voxcast::v1::ERROR_INTERNAL,
                                      "The series is not resident on " + cfg.name + " (a placement bug).");
                    } else if (it->second->cuda &&  // 8-bit frames come back from the GPU: 4× less to copy
                               std::none_of(jobs.begin(), jobs.end(), [](const RenderJob& j) {
                                   return j.codec == voxcast::v1::CODEC_RAW_FLOAT;
                               })) {
                        gpuBatches.emplace_back(it->second.get(), &jobs);
                    } else {
                        renderOneByOne(*it->second, jobs, times);
                    }
                }
                renderGpuBatches(gpuBatches, cfg, encode, sendError, times);
                // Every resident (a sum of its buffer sizes; the jobs themselves moved on to the encoders).
                for (auto& [id, r] : cache) {
                    if (!r->cuda) continue;
                    const std::uint64_t now = r->cuda->deviceBytes();
                    if (now <= r->bytes) continue;
                    r->bytes = now;
                    grown.emplace_back(id, now);
                }
            }
            sendEvent(Ready{cfg.index, times, std::move(grown)});
        }
    } catch (const zmq::error_t&) {
        // ETERM: the server is stopping.
    }
}

}  // namespace vx::server
