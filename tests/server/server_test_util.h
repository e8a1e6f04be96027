#pragma once
// Helpers of the server tests: an in-process server on an ephemeral loopback port, a captured log,
// data folders built from links to the shared CT data or from small generated volumes.
#include <algorithm>
#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/test_data.h"
#include "vx/geometry/camera.h"
#include "vx/io/volume_io.h"
#include "vx/net/client.h"
#include "vx/server/server.h"

namespace vx::test {

/// The log of a server, kept for assertions.
struct LogCapture {
    std::mutex m;
    std::vector<std::string> lines;
    std::function<void(const std::string&)> sink() {
        return [this](const std::string& l) {
            std::lock_guard<std::mutex> lock(m);
            lines.push_back(l);
        };
    }
    bool contains(const std::string& s) {
        std::lock_guard<std::mutex> lock(m);
        return std::any_of(lines.begin(), lines.end(), [&](const std::string& l) { return l.find(s) != std::string::npos; });
    }
    std::string dump() {
        std::lock_guard<std::mutex> lock(m);
        std::string out;
        for (const auto& l : lines) out += l + "\n";
        return out;
    }
};

struct TestServer {
    LogCapture log;
    std::unique_ptr<server::Server> server;
    std::string endpoint;

    explicit TestServer(server::ServerConfig cfg) {
        if (cfg.listen.empty()) cfg.listen = {"tcp://127.0.0.1:0"};
        cfg.log = log.sink();
        server = std::make_unique<server::Server>(std::move(cfg));
        endpoint = server->endpoints().front();
    }
    net::ClientOptions clientOptions(const std::string& name = "test") const {
        net::ClientOptions o;
        o.address = endpoint;
        o.timeoutMs = 120000;  // a loaded 2-core CI machine renders slowly; never hit when healthy
        o.clientName = name;
        return o;
    }
};

inline fs::path torsoDicomDir() { return unpackedDataDir() / "ct_torso_pancreas_dicom" / "dicom"; }
inline fs::path headNrrd() { return sharedDataDir() / "ct_head_vtk_headsq" / "head.nrrd"; }

/// A small int16 volume with a bright ball, written as NRRD; `seed` makes the files (and ids) differ.
inline void writeBallVolume(const fs::path& file, std::array<int, 3> dims, int seed) {
    Volume v(dims, ScalarType::Int16);
    auto& vox = v.voxels<std::int16_t>();
    const double cx = dims[0] / 2.0, cy = dims[1] / 2.0, cz = dims[2] / 2.0;
    const double r2 = std::min({cx, cy, cz}) * std::min({cx, cy, cz}) * 0.5;
    std::size_t i = 0;
    for (int z = 0; z < dims[2]; ++z)
        for (int y = 0; y < dims[1]; ++y)
            for (int x = 0; x < dims[0]; ++x, ++i) {
                const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz);
                vox[i] = static_cast<std::int16_t>(d2 < r2 ? 1000 + seed : -1000);
            }
    v.modality = "CT";
    v.invalidateRange();
    saveNrrd(v, file);
}

/// A perspective view of a volume from its catalog metadata (the CLI's --view 30,20).
inline net::RenderRequest viewRequest(const net::VolumeMeta& m, int w, int h) {
    net::RenderRequest q;
    q.seriesId = m.series.id;
    q.projection = projectionForNamedView(NamedView{30, 20, 1}, m.series.dims, m.indexToPatient, w, h);
    q.width = w;
    q.height = h;
    return q;
}

}  // namespace vx::test
