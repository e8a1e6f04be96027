// `voxcast` as a user runs it: JSON on stdout, progress on stderr, clear errors and exit codes.
#include <array>
#include <cstdio>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/synthetic_dicom.h"
#include "support/test_data.h"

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
