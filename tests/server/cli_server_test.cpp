// `voxcast serve`, `voxcast info --server`, `voxcast render --server` and `voxcast keygen` as a user
// runs them: a real server process, real sockets, SIGTERM for a clean stop.
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "server_test_util.h"
#include "vx/net/curve.h"

namespace vx::test {
namespace {

struct RunResult {
    int exitCode;
    std::string out, err;
};

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

RunResult runVoxcast(const std::string& args, const fs::path& scratch) {
    const std::string cmd = std::string(VX_VOXCAST_BINARY) + " " + args + " >" + (scratch / "out").string() +
                            " 2>" + (scratch / "err").string();
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(scratch / "out"), slurp(scratch / "err")};
}

/// `voxcast serve` as a child process; its endpoint read from its stdout.
struct ServeProcess {
    pid_t pid = -1;
    std::string endpoint;
    fs::path out, err;
    ServeProcess(const std::vector<std::string>& args, const fs::path& scratch)
        : out(scratch / "serve.out"), err(scratch / "serve.err") {
        pid = ::fork();
        if (pid == 0) {
            std::freopen(out.c_str(), "w", stdout);
            std::freopen(err.c_str(), "w", stderr);
            std::vector<char*> argv{const_cast<char*>(VX_VOXCAST_BINARY), const_cast<char*>("serve")};
            for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
            argv.push_back(nullptr);
            ::execv(VX_VOXCAST_BINARY, argv.data());
            ::_exit(127);
        }
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
        while (std::chrono::steady_clock::now() < deadline) {
            const std::string o = slurp(out);
            if (o.find('\n') != std::string::npos) {
                endpoint = o.substr(0, o.find('\n'));
                return;
            }
            int status = 0;
            if (::waitpid(pid, &status, WNOHANG) == pid) {
                pid = -1;
                return;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
    }
    /// SIGTERM, then the exit code (−1: it did not stop within 20 s).
    int stop() {
        if (pid <= 0) return -1;
        ::kill(pid, SIGTERM);
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
        int status = 0;
        while (std::chrono::steady_clock::now() < deadline) {
            if (::waitpid(pid, &status, WNOHANG) == pid) {
                pid = -1;
                return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &status, 0);
        pid = -1;
        return -1;
    }
    ~ServeProcess() {
        if (pid > 0) stop();
    }
};

TEST(CliServer, InfoAndRenderThroughAServeProcessMatchTheLocalRender) {
    TempDir tmp("cli-serve");
    writeBallVolume(tmp.path / "ball.nrrd", {40, 36, 30}, 3);
    ServeProcess serve({"--listen", "ipc://" + (tmp.path / "voxcast.sock").string(), "--data", tmp.path.string(),
                        "--devices", "cpu"},
                       tmp.path);
    ASSERT_FALSE(serve.endpoint.empty()) << slurp(serve.err);
    EXPECT_EQ(serve.endpoint.rfind("ipc://", 0), 0u);

    const RunResult info = runVoxcast("info --server " + serve.endpoint, tmp.path);
    ASSERT_EQ(info.exitCode, 0) << info.err;
    const auto j = nlohmann::json::parse(info.out);
    ASSERT_EQ(j["series"].size(), 1u);
    const auto& s = j["series"][0];
    EXPECT_EQ(s["dims"], nlohmann::json({40, 36, 30}));
    for (const char* key : {"seriesInstanceUid", "spacing", "modality", "description", "id"})
        EXPECT_TRUE(s.contains(key)) << key;
    const std::string id = s["id"];

    const std::string common = " --size 48x40 --view 20,15 --mode mip --clip 1,0,0,-5";
    const RunResult remote = runVoxcast("render --server " + serve.endpoint + " --series " + id + " --out " +
                                            (tmp.path / "remote.png").string() + " --raw " +
                                            (tmp.path / "remote.raw").string() + common,
                                        tmp.path);
    ASSERT_EQ(remote.exitCode, 0) << remote.err;
    const RunResult local = runVoxcast("render " + (tmp.path / "ball.nrrd").string() + " --out " +
                                           (tmp.path / "local.png").string() + " --raw " +
                                           (tmp.path / "local.raw").string() + common,
                                       tmp.path);
    ASSERT_EQ(local.exitCode, 0) << local.err;
    EXPECT_EQ(slurp(tmp.path / "remote.raw"), slurp(tmp.path / "local.raw"));
    EXPECT_EQ(slurp(tmp.path / "remote.png"), slurp(tmp.path / "local.png"));
    // The lossless PNG path (no --raw) writes the same file too.
    const RunResult png = runVoxcast("render --server " + serve.endpoint + " --series " + id + " --out " +
                                         (tmp.path / "remote2.png").string() + common,
                                     tmp.path);
    ASSERT_EQ(png.exitCode, 0) << png.err;
    EXPECT_EQ(slurp(tmp.path / "remote2.png"), slurp(tmp.path / "local.png"));

    const RunResult unknown =
        runVoxcast("render --server " + serve.endpoint + " --series nope --out " + (tmp.path / "x.png").string(), tmp.path);
    EXPECT_NE(unknown.exitCode, 0);
    EXPECT_NE(unknown.err.find("No series with id 'nope'"), std::string::npos) << unknown.err;

    EXPECT_EQ(serve.stop(), 0) << slurp(serve.err);
    const std::string log = slurp(serve.err);
    EXPECT_NE(log.find("started by 'voxcast render'"), std::string::npos) << log;
    EXPECT_NE(log.find("stopped"), std::string::npos) << log;
}

TEST(CliServer, SegmentsThroughAServeProcessMatchTheLocalRenderWithTheLabelMap) {
    TempDir tmp("cli-serve-seg");
    const std::array<int, 3> dims{40, 36, 30};
    const fs::path data = tmp.path / "data", ball = data / "ball.nrrd", labels = data / "ball_labels.nrrd";
    fs::create_directories(data);
    writeBallVolume(ball, dims, 3);
    writeBallLabels(labels, dims);
    const fs::path rightTf = tmp.path / "right.json";
    TransferFunction({{-1000, 0, 0, 0, 0}, {1100, 0.5, 0.1, 0.45, 0.1}}, 1.0, "right").save(rightTf);
    ServeProcess serve({"--listen", "ipc://" + (tmp.path / "voxcast.sock").string(), "--data", data.string(),
                        "--devices", "cpu"},
                       tmp.path);
    ASSERT_FALSE(serve.endpoint.empty()) << slurp(serve.err);
    const RunResult list = runVoxcast("info --server " + serve.endpoint, tmp.path);
    ASSERT_EQ(list.exitCode, 0) << list.err;
    const std::string id = nlohmann::json::parse(list.out)["series"].at(0)["id"];

    // info --series: each segment with its label, the table's name and its voxel count.
    const RunResult info = runVoxcast("info --server " + serve.endpoint + " --series " + id, tmp.path);
    ASSERT_EQ(info.exitCode, 0) << info.err;
    const auto segments = nlohmann::json::parse(info.out)["segments"];
    ASSERT_EQ(segments.size(), 2u) << info.out;
    const Volume map = loadLabelMap(labels, loadVolume(ball));
    std::map<int, std::uint64_t> counts;
    for (std::uint8_t v : map.voxels<std::uint8_t>()) ++counts[v];
    EXPECT_EQ(segments[0]["label"], 3);
    EXPECT_EQ(segments[0]["name"], "left");
    EXPECT_EQ(segments[0]["voxelCount"], counts[3]);
    EXPECT_EQ(segments[1]["label"], 7);
    EXPECT_EQ(segments[1]["name"], "right");
    EXPECT_EQ(segments[1]["voxelCount"], counts[7]);
    EXPECT_GT(counts[3], 100u);

    // --hide and --segment-tf, then --show-only: the files of the local render with --labels.
    const std::string common = " --size 48x40 --view 20,15";
    for (const std::string& segmentArgs : {" --hide 3 --segment-tf 7=" + rightTf.string(), std::string(" --show-only 7")}) {
        const RunResult remote = runVoxcast("render --server " + serve.endpoint + " --series " + id + " --out " +
                                                (tmp.path / "remote.png").string() + " --raw " +
                                                (tmp.path / "remote.raw").string() + common + segmentArgs,
                                            tmp.path);
        ASSERT_EQ(remote.exitCode, 0) << remote.err;
        const RunResult local = runVoxcast("render " + ball.string() + " --labels " + labels.string() + " --out " +
                                               (tmp.path / "local.png").string() + " --raw " +
                                               (tmp.path / "local.raw").string() + common + segmentArgs,
                                           tmp.path);
        ASSERT_EQ(local.exitCode, 0) << local.err;
        EXPECT_EQ(slurp(tmp.path / "remote.raw"), slurp(tmp.path / "local.raw")) << segmentArgs;
        EXPECT_EQ(slurp(tmp.path / "remote.png"), slurp(tmp.path / "local.png")) << segmentArgs;
    }
    const RunResult all = runVoxcast("render " + ball.string() + " --out " + (tmp.path / "all.png").string() + common,
                                     tmp.path);
    ASSERT_EQ(all.exitCode, 0) << all.err;
    EXPECT_NE(slurp(tmp.path / "all.png"), slurp(tmp.path / "local.png")) << "--show-only 7 must hide something";

    // Misuse: a clear sentence and exit 2.
    const std::string out = " --out " + (tmp.path / "x.png").string();
    const RunResult withLabels = runVoxcast("render --server " + serve.endpoint + " --series " + id + " --labels " +
                                                labels.string() + " --hide 3" + out,
                                            tmp.path);
    EXPECT_EQ(withLabels.exitCode, 2);
    EXPECT_NE(withLabels.err.find("--labels is for local renders"), std::string::npos) << withLabels.err;
    const RunResult absent =
        runVoxcast("render --server " + serve.endpoint + " --series " + id + " --hide 99" + out, tmp.path);
    EXPECT_EQ(absent.exitCode, 2);
    EXPECT_NE(absent.err.find("--hide: label 99 is not in the label map"), std::string::npos) << absent.err;
    EXPECT_EQ(serve.stop(), 0) << slurp(serve.err);
}

TEST(CliServer, KeygenAndACurveServer) {
    if (!net::curveAvailable()) GTEST_SKIP() << "this libzmq has no CurveZMQ";
    TempDir tmp("cli-curve");
    writeBallVolume(tmp.path / "ball.nrrd", {16, 16, 16}, 1);
    const RunResult k1 = runVoxcast("keygen " + (tmp.path / "server").string(), tmp.path);
    ASSERT_EQ(k1.exitCode, 0) << k1.err;
    const RunResult k2 = runVoxcast("keygen " + (tmp.path / "client").string(), tmp.path);
    ASSERT_EQ(k2.exitCode, 0) << k2.err;
    EXPECT_EQ(fs::status(tmp.path / "server.key").permissions() & fs::perms::others_read, fs::perms::none);
    EXPECT_NE(runVoxcast("keygen " + (tmp.path / "server").string(), tmp.path).exitCode, 0) << "no silent overwrite";
    ServeProcess serve({"--listen", "tcp://127.0.0.1:0", "--data", tmp.path.string(), "--devices", "cpu",
                        "--curve-secret", (tmp.path / "server.key").string(), "--curve-allow",
                        (tmp.path / "client.pub").string()},
                       tmp.path);
    ASSERT_FALSE(serve.endpoint.empty()) << slurp(serve.err);
    const RunResult ok = runVoxcast("info --server " + serve.endpoint + " --server-key " +
                                        (tmp.path / "server.pub").string() + " --client-key " +
                                        (tmp.path / "client.key").string(),
                                    tmp.path);
    EXPECT_EQ(ok.exitCode, 0) << ok.err;
    const RunResult refused = runVoxcast("info --server " + serve.endpoint + " --server-key " +
                                             (tmp.path / "server.pub").string() + " --timeout 500",
                                         tmp.path);
    EXPECT_NE(refused.exitCode, 0);
    EXPECT_EQ(serve.stop(), 0);
    EXPECT_NE(slurp(serve.err).find("curve: refused"), std::string::npos);
}

}  // namespace
}  // namespace vx::test
