// `voxcast` as a user runs it: JSON on stdout, progress on stderr, clear errors and exit codes.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/synthetic_dicom.h"
#include "support/test_data.h"
#include "vx/codec/png.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

struct RunResult {
    int exitCode;
    std::string out, err;
};

RunResult runVoxcast(const std::string& args) {
    test::TempDir tmp("cli");
    const std::string cmd = std::string(VX_VOXCAST_BINARY) + " " + args + " >" + (tmp.path / "out").string() +
                            " 2>" + (tmp.path / "err").string();
    const int status = std::system(cmd.c_str());
    auto slurp = [](const fs::path& p) {
        std::ifstream in(p);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(tmp.path / "out"), slurp(tmp.path / "err")};
}

TEST(Cli, HelpExplainsTheCommands) {
    const RunResult r = runVoxcast("--help");
    EXPECT_EQ(r.exitCode, 0);
    EXPECT_NE(r.out.find("info"), std::string::npos);
    const RunResult i = runVoxcast("info --help");
    EXPECT_EQ(i.exitCode, 0);
    EXPECT_NE(i.out.find("indexToPatient"), std::string::npos);
}

TEST(Cli, InfoPrintsJsonForASeries) {
    test::TempDir tmp("cli-series");
    test::SyntheticSeries s;
    s.write(tmp.path);
    const RunResult r = runVoxcast("info " + tmp.path.string());
    ASSERT_EQ(r.exitCode, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["dims"], nlohmann::json({6, 8, 5}));
    EXPECT_EQ(j["seriesInstanceUid"], s.base.seriesUid);
    EXPECT_EQ(j["id"], s.base.seriesUid);
    EXPECT_EQ(j["indexToPatient"].size(), 16u);
    EXPECT_EQ(j["valueRange"], nlohmann::json({0.0, 46.0}));  // 10·4 + 6
    EXPECT_EQ(j["modality"], "CT");
    EXPECT_NE(r.err.find("%"), std::string::npos);  // progress went to stderr
}

TEST(Cli, InfoListsSeveralSeries) {
    test::TempDir tmp("cli-multi");
    test::SyntheticSeries a, b;
    b.base.seriesUid = "1.2.826.0.1.3680043.8.498.77";
    a.write(tmp.path / "a");
    b.write(tmp.path / "b");
    const RunResult r = runVoxcast("info " + tmp.path.string());
    ASSERT_EQ(r.exitCode, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    ASSERT_EQ(j["series"].size(), 2u);
    const RunResult one = runVoxcast("info " + tmp.path.string() + " --series " + b.base.seriesUid);
    ASSERT_EQ(one.exitCode, 0) << one.err;
    EXPECT_EQ(nlohmann::json::parse(one.out)["seriesInstanceUid"], b.base.seriesUid);
}

TEST(Cli, BadInputExitsNonZeroWithTheReason) {
    const RunResult r = runVoxcast("info /nonexistent/x.nrrd");
    EXPECT_NE(r.exitCode, 0);
    EXPECT_NE(r.err.find("no such file"), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty());
    const RunResult u = runVoxcast("info");
    EXPECT_NE(u.exitCode, 0);
    EXPECT_NE(u.err.find("PATH"), std::string::npos) << u.err;
    const RunResult bogus = runVoxcast("frobnicate");
    EXPECT_NE(bogus.exitCode, 0);
}

TEST(Cli, PhantomWritesALoadableVolume) {
    test::TempDir tmp("cli-phantom");
    const std::string f = (tmp.path / "p.nrrd").string();
    ASSERT_EQ(runVoxcast("phantom --out " + f + " --dims 32 24 16").exitCode, 0);
    const RunResult r = runVoxcast("info " + f);
    ASSERT_EQ(r.exitCode, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out)["dims"], nlohmann::json({32, 24, 16}));
    EXPECT_NE(runVoxcast("phantom --out " + f + " --dims 0 24 16").exitCode, 0);
}

TEST(Cli, InfoOnTheRealTorso) {
    VX_REQUIRE_SHARED_DATA();
    const RunResult r = runVoxcast("info " + (test::unpackedDataDir() / "ct_torso_pancreas_dicom" / "dicom").string());
    ASSERT_EQ(r.exitCode, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["dims"], nlohmann::json({512, 512, 134}));
    EXPECT_EQ(j["valueRange"], nlohmann::json({-1000.0, 1988.0}));
    EXPECT_EQ(j["modality"], "CT");
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

/// A small phantom on disk, written once per test process and removed at its exit.
const std::string& phantomFile() {
    static const test::TempDir dir("cli-phantom");
    static const std::string path = [] {
        const fs::path p = dir.path / "phantom.nrrd";
        const RunResult r = runVoxcast("phantom --out " + p.string() + " --dims 48 48 32");
        if (r.exitCode != 0) throw std::runtime_error("phantom failed: " + r.err);
        return p.string();
    }();
    return path;
}

TEST(CliRender, WritesAPngAndTheRawFloatFrame) {
    test::TempDir tmp("cli-render");
    const std::string png = (tmp.path / "f.png").string(), raw = (tmp.path / "f.raw").string();
    const RunResult r = runVoxcast("render " + phantomFile() + " --out " + png + " --raw " + raw +
                                   " --size 40x30 --preset ct-bone --view 20,10");
    ASSERT_EQ(r.exitCode, 0) << r.err;
    const Image8 img = readPng(png);
    EXPECT_EQ(img.width, 40);
    EXPECT_EQ(img.height, 30);
    EXPECT_EQ(fs::file_size(raw), 40u * 30u * 4u * sizeof(float));
    // The PNG is the raw frame over black, quantised.
    std::ifstream in(raw, std::ios::binary);
    std::vector<float> rgba(40 * 30 * 4);
    in.read(reinterpret_cast<char*>(rgba.data()), static_cast<std::streamsize>(rgba.size() * sizeof(float)));
    int lit = 0;
    for (int i = 0; i < 40 * 30; ++i) {
        EXPECT_NEAR(img.pixels[i * 3], std::round(std::clamp(rgba[i * 4], 0.f, 1.f) * 255.f), 0.5);
        lit += img.pixels[i * 3] > 10;
    }
    EXPECT_GT(lit, 20);  // bone is visible
    // --repeat renders the same frame again and reports the median of the times.
    const RunResult again = runVoxcast("render " + phantomFile() + " --out " + png + " --raw " + raw +
                                       " --size 40x30 --preset ct-bone --view 20,10 --repeat 3");
    ASSERT_EQ(again.exitCode, 0) << again.err;
    EXPECT_NE(again.err.find("(median of 3)"), std::string::npos) << again.err;
    std::ifstream in2(raw, std::ios::binary);
    std::vector<float> rgba2(rgba.size());
    in2.read(reinterpret_cast<char*>(rgba2.data()), static_cast<std::streamsize>(rgba2.size() * sizeof(float)));
    EXPECT_EQ(rgba2, rgba) << "the same frame";
}

TEST(CliRender, ProjectionFileAndModes) {
    test::TempDir tmp("cli-proj");
    // An orthographic P: volume x → image x, y → y, z → depth (48 voxels deep → z ∈ [0, 1]).
    const fs::path p = tmp.path / "p.json";
    std::ofstream(p) << R"({"matrix": [1,0,0,0.5, 0,1,0,0.5, 0,0,0.03125,0.01, 0,0,0,1]})";
    for (const char* mode : {"mip", "minip", "average", "composite"}) {
        const RunResult r = runVoxcast("render " + phantomFile() + " --out " + (tmp.path / "m.png").string() +
                                       " --projection " + p.string() + " --size 48x48 --mode " + mode);
        EXPECT_EQ(r.exitCode, 0) << mode << ": " << r.err;
    }
}

TEST(CliRender, BadOptionsAreRefusedWithTheReason) {
    test::TempDir tmp("cli-bad");
    const std::string out = " --out " + (tmp.path / "x.png").string();
    const std::string vol = phantomFile();
    struct Case {
        std::string args, expect;
    };
    const fs::path nanP = tmp.path / "nan.json";
    std::ofstream(nanP) << R"({"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,0]})";  // singular
    for (const Case& c : std::vector<Case>{
             {"render " + vol + out + " --size 0x10", ""},
             {"render " + vol + out + " --size big", "WxH"},
             {"render " + vol + out + " --mode xray", "--mode"},
             {"render " + vol + out + " --clip 1,2,3", "--clip"},
             {"render " + vol + out + " --clip 1,2,3,nan", "--clip"},
             {"render " + vol + out + " --step 0", ""},
             {"render " + vol + out + " --ert 1.5", ""},
             {"render " + vol + out + " --preset no-such-preset", "no preset named"},
             {"render " + vol + out + " --preset ../../etc/passwd", "not a preset name"},
             {"render " + vol + out + " --tf /nonexistent.json", "nonexistent.json"},
             {"render " + vol + out + " --projection " + nanP.string(), ""},
             {"render " + vol + out + " --view 1,2,3,4", ""},
             {"render " + vol + out + " --backend gpu", "--backend"},
             {"render " + vol + out + " --backend cuda --sampler magic", "--sampler"},
             {"render " + vol + out + " --repeat 0", "--repeat"},
             {"render " + vol + out + " --repeat 100000", "--repeat"},
             {"render /nonexistent" + out, "no such file"},
             // The server's rendering and encoding knobs, refused before it binds or scans.
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-skip sideways", "--gpu-skip"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --ray-segments 3", "--ray-segments"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-max-batch 0", "--gpu-max-batch"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-max-batch 65", "--gpu-max-batch"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-concurrent-series 0", "--gpu-concurrent-series"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-concurrent-series 17", "--gpu-concurrent-series"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-tfs-per-launch 0", "--gpu-tfs-per-launch"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --gpu-tfs-per-launch 5", "--gpu-tfs-per-launch"},
             {"serve --listen tcp://127.0.0.1:0 --data /nonexistent --jpeg-strip-threads 0", "--jpeg-strip-threads"},
         }) {
        const RunResult r = runVoxcast(c.args);
        EXPECT_NE(r.exitCode, 0) << c.args;
        EXPECT_NE(r.exitCode, -1) << c.args << " crashed";
        EXPECT_GE(r.exitCode, 1) << c.args;
        EXPECT_LE(r.exitCode, 2) << c.args << ": " << r.err;  // a clean error, not a signal or abort
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << ": " << r.err;
    }
}

TEST(CliBench, BadCudaVariantsAreRefusedBeforeAnythingLoads) {
    // Checked while parsing: the volume (here a path that does not exist) is never opened.
    for (const std::string& opt : {std::string("--gpu-skip sideways"), std::string("--gradient guess"),
                                   std::string("--tile-order random"), std::string("--sample-batching many"),
                                   std::string("--ray-segments 3"), std::string("--cull-transparent maybe"),
                                   std::string("--block-shape round"), std::string("--read-back dma"),
                                   std::string("--piece-round 5000"), std::string("--dependent-launch soon"),
                                   std::string("--skip-passes twice"),
                                   std::string("--table-precision double"), std::string("--bricks 8,a"),
                                   std::string("--bricks 64,8"), std::string("--bricks 1,8,16,32,64")}) {
        const RunResult r = runVoxcast("bench /nonexistent.nrrd --backend cuda " + opt);
        EXPECT_GE(r.exitCode, 1) << opt;
        EXPECT_LE(r.exitCode, 2) << opt << ": " << r.err;  // a clean error, not a signal or abort
        EXPECT_NE(r.err.find(opt.substr(0, opt.find(' '))), std::string::npos) << opt << ": " << r.err;
        EXPECT_EQ(r.err.find("no such file"), std::string::npos) << opt << ": " << r.err;
    }
    const RunResult cam = runVoxcast("bench /nonexistent.nrrd --camera-json /x.json");
    EXPECT_GE(cam.exitCode, 1);
    EXPECT_LE(cam.exitCode, 2) << cam.err;
    EXPECT_NE(cam.err.find("--camera-json needs --backend cuda"), std::string::npos) << cam.err;
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(CliRender, SegmentsFromALabelMapHideAndRecolourOrgans) {
    VX_REQUIRE_SHARED_DATA();
    const fs::path dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
    const fs::path labels = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd";
    if (!fs::is_directory(dicom)) GTEST_SKIP() << "the abdomen CT is not unpacked under " << dicom;
    test::TempDir tmp("cli-seg");
    const fs::path liverTf = tmp.path / "liver.json";
    std::ofstream(liverTf) << R"({"schema": "voxcast.tf/1", "unitDistance": 1.0, "points": [
        {"x": -1000, "a": 0.2, "r": 0.2, "g": 0.0, "b": 0.0}, {"x": 2000, "a": 0.2, "r": 0.2, "g": 0.0, "b": 0.0}]})";
    const std::string base = "render " + dicom.string() + " --size 64x64 --view 0,80 --labels " + labels.string();
    auto render = [&](const std::string& name, const std::string& extra) {
        const fs::path png = tmp.path / (name + ".png");
        const RunResult r = runVoxcast(base + " --out " + png.string() + " " + extra);
        EXPECT_EQ(r.exitCode, 0) << extra << ": " << r.err;
        return r.exitCode == 0 ? readPng(png.string()) : Image8{};
    };
    const Image8 red = render("red", "--segment-tf 5=" + liverTf.string());
    const Image8 hidden = render("hidden", "--segment-tf 5=" + liverTf.string() + " --hide 5");
    // Unshaded: the headlight's specular term is white, so a shaded liver shows some green (up to
    // 0.04 where it shines), and only a TF's own colours tell what is hidden.
    const Image8 only = render("only", "--segment-tf 5=" + liverTf.string() + " --show-only 5 --no-shade");
    ASSERT_EQ(red.pixels.size(), 64u * 64u * 3u);
    ASSERT_EQ(hidden.pixels.size(), red.pixels.size());
    ASSERT_EQ(only.pixels.size(), red.pixels.size());
    int redder = 0, onlyLit = 0, onlyGreen = 0;
    for (std::size_t i = 0; i < red.pixels.size(); i += 3) {
        redder += red.pixels[i] > hidden.pixels[i] + 8;
        onlyLit += only.pixels[i] > 8;
        onlyGreen += only.pixels[i + 1] > 8;  // the liver's TF has no green: the rest is hidden
    }
    EXPECT_GT(redder, 100) << "the red liver shows from above, and hiding it removes it";
    EXPECT_GT(onlyLit, 100);
    EXPECT_EQ(onlyGreen, 0);

    const std::string out = " --out " + (tmp.path / "x.png").string();
    const std::string vol = "render " + dicom.string() + " --size 16x16" + out;
    struct Case {
        std::string args, expect;
    };
    for (const Case& c : std::vector<Case>{
             {vol + " --hide 5", "need --labels"},
             {vol + " --labels " + labels.string() + " --hide 5,x", "--hide"},
             {vol + " --labels " + labels.string() + " --hide 200", "200"},
             {vol + " --labels " + labels.string() + " --hide 5 --show-only 1", "exclude"},
             {vol + " --labels " + labels.string() + " --show-only 200", "200"},
             {vol + " --labels " + labels.string() + " --segment-tf 5", "ID=FILE"},
             {vol + " --labels " + labels.string() + " --segment-tf 5=/nonexistent.json", "nonexistent"},
             {vol + " --labels " + labels.string() + " --mode mip", "composite"},
             {vol + " --labels /nonexistent.nrrd", "nonexistent"},
         }) {
        const RunResult r = runVoxcast(c.args);
        EXPECT_GE(r.exitCode, 1) << c.args;
        EXPECT_LE(r.exitCode, 2) << c.args << ": " << r.err;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << ": " << r.err;
    }
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(CliRender, NavigateFramesAnOrganAndExcludesTheOtherCameras) {
    VX_REQUIRE_SHARED_DATA();
    const fs::path dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
    const fs::path labels = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd";
    if (!fs::is_directory(dicom)) GTEST_SKIP() << "the abdomen CT is not unpacked under " << dicom;
    test::TempDir tmp("cli-navigate");
    // The spleen (label 1) in green, which nothing else is: its pixels are the green ones.
    const fs::path green = tmp.path / "green.json";
    std::ofstream(green) << R"({"schema": "voxcast.tf/1", "unitDistance": 1.0, "points": [
        {"x": -1000, "a": 0.2, "r": 0.0, "g": 0.2, "b": 0.0}, {"x": 2000, "a": 0.2, "r": 0.0, "g": 0.2, "b": 0.0}]})";
    const std::string base = "render " + dicom.string() + " --size 64x64 --labels " + labels.string() +
                             " --segment-tf 1=" + green.string();
    auto greenShare = [&](const std::string& extra, std::string* err = nullptr) {
        const fs::path png = tmp.path / "f.png";
        const RunResult r = runVoxcast(base + " --out " + png.string() + " " + extra);
        EXPECT_EQ(r.exitCode, 0) << extra << ": " << r.err;
        if (err) *err = r.err;
        const Image8 img = readPng(png.string());
        int n = 0;
        for (std::size_t i = 0; i + 2 < img.pixels.size(); i += 3) n += img.pixels[i + 1] > img.pixels[i] + 16;
        return double(n) / (64.0 * 64.0);
    };
    std::string err;
    const double navigated = greenShare("--navigate 1", &err);
    const double plain = greenShare("--view 0,0");
    EXPECT_NE(err.find("navigate: label 1 seen from az"), std::string::npos) << err;
    // Framed at 85 % of the image, the spleen covers about 29 % of it (navigate_test); seen with
    // the whole volume framed, a few percent.
    EXPECT_GT(navigated, 0.15);
    EXPECT_GT(navigated, 3.0 * plain) << "plain " << plain;

    const std::string vol = "render " + dicom.string() + " --size 16x16 --out " + (tmp.path / "x.png").string();
    const std::string lab = vol + " --labels " + labels.string();
    struct Case {
        std::string args, expect;
    };
    for (const Case& c : std::vector<Case>{
             {vol + " --navigate 5", "needs --labels"},
             {lab + " --navigate 5 --view 0,0", "excludes --view"},
             {lab + " --navigate 5 --projection p.json", "excludes --view and --projection"},
             {lab + " --navigate 200", "200"},
             {lab + " --navigate 5,6", "one label"},
             {lab + " --navigate x", "--navigate"},
             {lab + " --navigate 5 --hide 5", "hidden"},
             {lab + " --navigate 5 --show-only 1", "hidden"},
         }) {
        const RunResult r = runVoxcast(c.args);
        EXPECT_EQ(r.exitCode, 2) << c.args << ": " << r.err;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << ": " << r.err;
    }
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(CliSegExport, WritesASegThatRendersAsItsLabelMapDoes) {
    VX_REQUIRE_SHARED_DATA();
    const fs::path dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
    const fs::path dir = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg";
    if (!fs::is_directory(dicom)) GTEST_SKIP() << "the abdomen CT is not unpacked under " << dicom;
    test::TempDir tmp("cli-seg-export");
    const fs::path seg = tmp.path / "organs.dcm";
    const RunResult w = runVoxcast("seg-export " + (dir / "labels.nrrd").string() + " " + dicom.string() + " " +
                                   seg.string() + " --names " + (dir / "labels.csv").string());
    ASSERT_EQ(w.exitCode, 0) << w.err;
    EXPECT_NE(w.err.find("wrote 31 segments"), std::string::npos) << w.err;
    const std::string base = "render " + dicom.string() + " --size 48x48 --view 10,70 --show-only 5,1 --labels ";
    const RunResult fromSeg = runVoxcast(base + seg.string() + " --out " + (tmp.path / "seg.png").string());
    const RunResult fromNrrd = runVoxcast(base + (dir / "labels.nrrd").string() + " --out " + (tmp.path / "nrrd.png").string());
    ASSERT_EQ(fromSeg.exitCode, 0) << fromSeg.err;
    ASSERT_EQ(fromNrrd.exitCode, 0) << fromNrrd.err;
    const Image8 a = readPng((tmp.path / "seg.png").string()), b = readPng((tmp.path / "nrrd.png").string());
    EXPECT_EQ(a.pixels, b.pixels) << "the SEG holds the same labels";
    EXPECT_GT(std::count_if(a.pixels.begin(), a.pixels.end(), [](std::uint8_t v) { return v > 8; }), 100);

    struct Case {
        std::string args, expect;
    };
    for (const Case& c : std::vector<Case>{
             {"seg-export /nonexistent.nrrd " + dicom.string() + " " + seg.string(), "no such file"},
             {"seg-export " + (dir / "labels.nrrd").string() + " /nonexistent " + seg.string(), "no such file"},
             {"seg-export " + (dir / "labels.nrrd").string() + " " + dicom.string() + " /nonexistent/x.dcm", "cannot write"},
             {"render " + seg.string() + " --out " + (tmp.path / "x.png").string(), "a DICOM SEG (segmentation) is a label map"},
         }) {
        const RunResult r = runVoxcast(c.args);
        EXPECT_EQ(r.exitCode, 2) << c.args << ": " << r.err;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << ": " << r.err;
    }
}

}  // namespace
}  // namespace vx
