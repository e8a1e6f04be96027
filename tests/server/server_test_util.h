#pragma once
// Helpers of the server tests: an in-process server on an ephemeral loopback port, a captured log,
// data folders built from links to the shared CT data or from small generated volumes (ServedFolder:
// the fixture the tests share), and the local render options of a request.
#include <algorithm>
#include <atomic>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "support/test_data.h"
#include "vx/geometry/camera.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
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
/// The abdomen CT (20 slices) and its 31-label map on the DICOM grid, with the label table.
inline fs::path abdomenDicomDir() { return unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom"; }
inline fs::path abdomenLabels() { return sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd"; }
inline fs::path abdomenLabelTable() { return sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.csv"; }

/// Calls `voxel(i, x, inside)` for voxel i (x fastest) of a `dims` grid: `inside` whether it lies
/// in the centred ball that writeBallVolume draws and writeBallLabels labels.
template <class F>
void forEachBallVoxel(std::array<int, 3> dims, F&& voxel) {
    const double cx = dims[0] / 2.0, cy = dims[1] / 2.0, cz = dims[2] / 2.0;
    const double r2 = std::min({cx, cy, cz}) * std::min({cx, cy, cz}) * 0.5;
    std::size_t i = 0;
    for (int z = 0; z < dims[2]; ++z)
        for (int y = 0; y < dims[1]; ++y)
            for (int x = 0; x < dims[0]; ++x, ++i) {
                const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz);
                voxel(i, x, d2 < r2);
            }
}

/// A small int16 volume with a bright ball, written as NRRD; `seed` makes the files (and ids)
/// differ.
inline void writeBallVolume(const fs::path& file, std::array<int, 3> dims, int seed) {
    Volume v(dims, ScalarType::Int16);
    auto& vox = v.voxels<std::int16_t>();
    forEachBallVoxel(dims, [&](std::size_t i, int, bool inside) {
        vox[i] = static_cast<std::int16_t>(inside ? 1000 + seed : -1000);
    });
    v.modality = "CT";
    v.invalidateRange();
    saveNrrd(v, file);
}

/// A label map on the grid of writeBallVolume's volume of `dims`: 3 in the ball's half x < w/2, 7 in
/// the other half, 0 (background) around it; and a label table naming them "left" and "right".
inline void writeBallLabels(const fs::path& file, std::array<int, 3> dims) {
    Volume v(dims, ScalarType::UInt8);
    auto& vox = v.voxels<std::uint8_t>();
    forEachBallVoxel(dims, [&](std::size_t i, int x, bool inside) {
        vox[i] = inside ? (x < dims[0] / 2.0 ? 3 : 7) : 0;
    });
    v.invalidateRange();
    saveNrrd(v, file);
    std::ofstream(file.parent_path() / "labels.csv") << "label,name\n3,left\n7,right\n";
}

/// The fixture of the server tests: a scratch data folder that the test fills, and a server on it
/// with `cfg` (the folder, one CPU device; a test changes it before serve()).
struct ServedFolder {
    TempDir dir;
    server::ServerConfig cfg;
    std::unique_ptr<TestServer> ts;

    explicit ServedFolder(const std::string& name) : dir(name) {
        cfg.dataDir = dir.path;
        cfg.devices = {server::DeviceSpec{}};
    }
    /// The torso CT's DICOM series, linked in as torso/.
    ServedFolder& withTorso() {
        fs::create_directory_symlink(torsoDicomDir(), dir.path / "torso");
        return *this;
    }
    /// The abdomen CT's series (dicom/), its label map and its label table, linked in.
    ServedFolder& withAbdomen() {
        fs::create_directory_symlink(abdomenDicomDir(), dir.path / "dicom");
        fs::create_symlink(abdomenLabels(), dir.path / "labels.nrrd");
        fs::create_symlink(abdomenLabelTable(), dir.path / "labels.csv");
        return *this;
    }
    /// `count` ball volumes (writeBallVolume, seeds 0, 1, …): ball0.nrrd, ball1.nrrd, …
    ServedFolder& withBalls(int count, std::array<int, 3> dims = {48, 40, 32}) {
        for (int i = 0; i < count; ++i) writeBallVolume(dir.path / ("ball" + std::to_string(i) + ".nrrd"), dims, i);
        return *this;
    }
    /// A ball volume with its label map and label table (writeBallLabels) in the sub-folder `sub`.
    ServedFolder& withLabelledBall(const std::string& sub, std::array<int, 3> dims, int seed) {
        fs::create_directories(dir.path / sub);
        writeBallVolume(dir.path / sub / "ball.nrrd", dims, seed);
        writeBallLabels(dir.path / sub / "ball_labels.nrrd", dims);
        return *this;
    }
    /// Starts the server on the folder as it is now.
    TestServer& serve() {
        ts = std::make_unique<TestServer>(cfg);
        return *ts;
    }
};

/// Skips unless the abdomen CT is unpacked (ctest's unpack_test_data fixture) beside shared/.
#define VX_REQUIRE_ABDOMEN()                                                                               \
    do {                                                                                                   \
        VX_REQUIRE_SHARED_DATA();                                                                          \
        if (!fs::is_directory(::vx::test::abdomenDicomDir()) || !fs::exists(::vx::test::abdomenLabels()))  \
            GTEST_SKIP() << "the abdomen CT is not unpacked under " << ::vx::test::unpackedDataDir()      \
                         << " (ctest runs the unpack_test_data fixture first)";                           \
    } while (0)

/// The local renderer's options for a request (what the server must render for it).
inline RenderOptions localOptions(const net::RenderRequest& q) {
    RenderOptions o;
    o.projection = q.projection;
    o.width = q.width;
    o.height = q.height;
    o.mode = static_cast<IntegrationMode>(static_cast<int>(q.mode));
    o.step = q.step;
    o.ertThreshold = q.ertThreshold;
    o.skip = q.skip;
    o.shade = q.shade;
    o.preintegrate = q.preintegrate;
    o.jitter = q.jitter;
    o.float64 = q.float64;
    o.clipPlanes = q.clipPlanes;
    for (const std::uint32_t label : q.hiddenLabels) o.hiddenLabels.push_back(int(label));
    return o;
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
