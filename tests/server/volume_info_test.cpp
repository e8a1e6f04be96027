// What OpenVolume answers beyond the geometry (protocol 1.1): the exact histogram of the voxel
// values in VolumeInfo, and the LoadProgress replies that a client asking for them (want_progress)
// gets while the series loads, and that no other client ever sees.
#include <cmath>
#include <limits>
#include <optional>

#include <zmq.hpp>

#include "server_test_util.h"
#include "support/synthetic_dicom.h"
#include "device_worker.h"
#include "validate.h"
#include "voxcast.pb.h"
#include "vx/io/volume_info.h"
#include "wire.h"

namespace vx::test {
namespace {

namespace v1 = voxcast::v1;
using namespace std::chrono_literals;

/// The histogram as voxcast.proto defines it, voxel by voxel: nothing shared with the server's code.
std::vector<std::uint64_t> documentedHistogram(const Volume& v, int bins) {
    const auto [lo, hi] = v.valueRange();
    std::vector<std::uint64_t> counts(std::size_t(bins), 0);
    for (int z = 0; z < v.dims[2]; ++z)
        for (int y = 0; y < v.dims[1]; ++y)
            for (int x = 0; x < v.dims[0]; ++x) {
                const double value = v.at(x, y, z);
                if (!std::isfinite(value)) continue;
                const int k = hi > lo ? std::min(bins - 1, int(std::floor((value - lo) * bins / (hi - lo)))) : 0;
                ++counts[std::size_t(k)];
            }
    return counts;
}

/// A DICOM series of `slices` 64 × 48 slices: HU 10·k + (x + 2y) % 7 (synthetic_dicom.h).
fs::path writeDicomSeries(const fs::path& folder, int slices, const std::string& uid) {
    SyntheticSeries s;
    s.slices = slices;
    s.base.rows = 48;
    s.base.cols = 64;
    s.base.seriesUid = uid;
    s.write(folder);
    return folder;
}

// ---- the histogram ----------------------------------------------------------------------------

TEST(ValueHistogram, CountsEveryValueInTheDocumentedBin) {
    Volume v({7, 5, 3}, ScalarType::Float32);
    auto& vox = v.voxels<float>();
    for (std::size_t i = 0; i < vox.size(); ++i) vox[i] = float(std::sin(double(i)) * 100.0);
    vox[3] = std::numeric_limits<float>::quiet_NaN();
    vox[4] = -100.0f;  // the range's ends: the first and the last bin
    vox[5] = 100.0f;
    v.invalidateRange();
    const auto counts = valueHistogram(v, -100, 100, 10);
    ASSERT_EQ(counts.size(), 10u);
    std::uint64_t sum = 0;
    for (auto c : counts) sum += c;
    EXPECT_EQ(sum, vox.size() - 1) << "every finite value counted once, the NaN not";
    EXPECT_GE(counts.front(), 1u);
    EXPECT_GE(counts.back(), 1u);
    std::vector<std::uint64_t> expected(10, 0);
    for (float f : vox)
        if (std::isfinite(f)) ++expected[std::size_t(std::min(9, int(std::floor((double(f) + 100) * 10 / 200))))];
    EXPECT_EQ(counts, expected);
    // Outside [lo, hi]: not counted. A constant volume: all in bin 0.
    const auto narrow = valueHistogram(v, 0, 50, 5);
    std::uint64_t inside = 0;
    for (float f : vox) inside += f >= 0 && f <= 50;
    std::uint64_t narrowSum = 0;
    for (auto c : narrow) narrowSum += c;
    EXPECT_EQ(narrowSum, inside);
    Volume flat({4, 4, 4}, ScalarType::UInt8);
    EXPECT_EQ(valueHistogram(flat, 0, 0, 4), (std::vector<std::uint64_t>{64, 0, 0, 0}));
}

TEST(ValueHistogram, IntegerVolumesMatchTheVoxelByVoxelDefinition) {
    Volume v({33, 17, 9}, ScalarType::Int16);
    auto& vox = v.voxels<std::int16_t>();
    for (std::size_t i = 0; i < vox.size(); ++i) vox[i] = std::int16_t(int((i * 7919) % 4000) - 1024);
    v.invalidateRange();
    const auto [lo, hi] = v.valueRange();
    EXPECT_EQ(valueHistogram(v, lo, hi), documentedHistogram(v, kValueHistogramBins));
}

TEST(ServerVolumeInfo, CarriesTheExactHistogramOfTheLoadedVolume) {
    ServedFolder f("srv-histogram");
    const fs::path series = writeDicomSeries(f.dir.path / "series", 12, "1.2.826.0.1.3680043.8.498.71");
    writeBallVolume(f.dir.path / "ball.nrrd", {30, 28, 26}, 3);
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("histogram"));
    for (const auto& [id, volume] : {std::pair{std::string("1.2.826.0.1.3680043.8.498.71"), loadVolume(series)},
                                     std::pair{std::string(), loadVolume(f.dir.path / "ball.nrrd")}}) {
        const std::string seriesId = id.empty() ? volume.id : id;
        const net::VolumeMeta meta = c.openVolume(seriesId);
        ASSERT_EQ(meta.histogram.size(), std::size_t(kValueHistogramBins)) << seriesId;
        EXPECT_EQ(meta.histogramMin, volume.valueRange()[0]);
        EXPECT_EQ(meta.histogramMax, volume.valueRange()[1]);
        EXPECT_EQ(meta.histogram, documentedHistogram(volume, kValueHistogramBins)) << seriesId;
        // Opened again (resident now): the same counts.
        EXPECT_EQ(c.openVolume(seriesId).histogram, meta.histogram);
    }
}

TEST(ServerVolumeInfo, TheTorsoCtHistogramIsExact) {
    VX_REQUIRE_SHARED_DATA();
    ServedFolder f("srv-histogram-torso");
    TestServer& ts = f.withTorso().serve();
    const Volume vol = loadVolume(torsoDicomDir());
    net::Client c(ts.clientOptions("torso-histogram"));
    const net::VolumeMeta meta = c.openVolume(vol.seriesInstanceUid);
    const auto expected = documentedHistogram(vol, kValueHistogramBins);
    EXPECT_EQ(meta.histogram, expected);
    std::uint64_t sum = 0;
    for (auto n : meta.histogram) sum += n;
    EXPECT_EQ(sum, vol.voxelCount());
    // Air (−1024 and below) is the first bin; it is by far the most common value of a torso CT.
    EXPECT_EQ(std::max_element(meta.histogram.begin(), meta.histogram.end()) - meta.histogram.begin(), 0);
}

// ---- load progress ----------------------------------------------------------------------------

/// A client on a bare DEALER socket: sees every reply, interim ones too.
struct RawClient {
    zmq::context_t ctx{1};
    zmq::socket_t sock{ctx, zmq::socket_type::dealer};
    std::uint64_t nextId = 1;

    explicit RawClient(const std::string& endpoint) {
        sock.set(zmq::sockopt::linger, 0);
        sock.connect(endpoint);
        v1::Request hello;
        hello.mutable_hello()->set_client_name("raw");
        const std::uint64_t id = send(hello);
        const auto r = receive(60000);
        EXPECT_TRUE(r && r->request_id() == id && r->has_hello());
    }
    std::uint64_t send(v1::Request req) {
        req.set_request_id(nextId++);
        const auto header = wire::headerBytes();
        const std::string body = req.SerializeAsString();
        sock.send(zmq::buffer(header), zmq::send_flags::sndmore);
        sock.send(zmq::buffer(body), zmq::send_flags::none);
        return req.request_id();
    }
    std::uint64_t open(const std::string& seriesId, bool wantProgress) {
        v1::Request req;
        req.mutable_open_volume()->set_series_id(seriesId);
        req.mutable_open_volume()->set_want_progress(wantProgress);
        return send(req);
    }
    std::optional<v1::Reply> receive(int timeoutMs) {
        zmq::pollitem_t item{sock.handle(), 0, ZMQ_POLLIN, 0};
        if (zmq::poll(&item, 1, std::chrono::milliseconds(timeoutMs)) <= 0) return std::nullopt;
        std::vector<zmq::message_t> frames;
        do {
            zmq::message_t m;
            if (!sock.recv(m, zmq::recv_flags::none)) return std::nullopt;
            frames.push_back(std::move(m));
        } while (frames.back().more());
        std::vector<wire::Bytes> spans;
        for (auto& f : frames) spans.emplace_back(static_cast<const std::uint8_t*>(f.data()), f.size());
        wire::DecodedReply d = wire::decodeReply(spans);
        EXPECT_TRUE(d.ok) << d.message;
        return d.reply;
    }
    /// Every reply up to the first that is not a LoadProgress, then whatever else comes within
    /// `quietMs` (nothing should).
    std::vector<v1::Reply> repliesUntilFinal(int quietMs = 400) {
        std::vector<v1::Reply> out;
        while (true) {
            auto r = receive(120000);
            if (!r) {
                ADD_FAILURE() << "no final reply";
                return out;
            }
            out.push_back(*r);
            if (!r->has_load_progress()) break;
        }
        while (auto extra = receive(quietMs)) out.push_back(*extra);
        return out;
    }
};

/// Checks the replies to an OpenVolume that asked for progress; returns how many LoadProgress came.
std::size_t expectProgressThenVolumeInfo(const std::vector<v1::Reply>& replies, std::uint64_t id) {
    EXPECT_FALSE(replies.empty());
    if (replies.empty()) return 0;
    double last = -1;
    for (std::size_t i = 0; i + 1 < replies.size(); ++i) {
        const v1::Reply& r = replies[i];
        EXPECT_EQ(r.request_id(), id);
        EXPECT_TRUE(r.has_load_progress()) << "only LoadProgress before the VolumeInfo: " << r.DebugString();
        const double f = r.load_progress().fraction();
        EXPECT_GE(f, 0.0);
        EXPECT_LE(f, 1.0);
        EXPECT_GE(f, last) << "fractions never decrease";
        EXPECT_FALSE(r.load_progress().stage().empty());
        last = f;
    }
    EXPECT_EQ(replies.back().request_id(), id);
    EXPECT_TRUE(replies.back().has_volume_info()) << "the last reply is the VolumeInfo, nothing after it: "
                                                   << replies.back().DebugString();
    return replies.size() - 1;
}

TEST(ServerLoadProgress, ComesInOrderBeforeVolumeInfoOnlyToAClientThatAsked) {
    ServedFolder f("srv-progress");
    const std::string asked = "1.2.826.0.1.3680043.8.498.81", silent = "1.2.826.0.1.3680043.8.498.82",
                      shared = "1.2.826.0.1.3680043.8.498.83";
    writeDicomSeries(f.dir.path / "a", 60, asked);
    writeDicomSeries(f.dir.path / "b", 60, silent);
    writeDicomSeries(f.dir.path / "c", 60, shared);
    TestServer& ts = f.serve();

    RawClient a(ts.endpoint), b(ts.endpoint);
    const std::uint64_t idA = a.open(asked, true);
    const auto repliesA = a.repliesUntilFinal();
    const std::size_t progressA = expectProgressThenVolumeInfo(repliesA, idA);
    EXPECT_GE(progressA, 2u) << "at least the first report and the last";
    ASSERT_GE(repliesA.size(), 2u);
    EXPECT_EQ(repliesA[repliesA.size() - 2].load_progress().fraction(), 1.0) << "the last report is the end";
    EXPECT_LE(progressA, 103u) << "throttled: at most one per 1 % besides the first and last";

    // Not asked: exactly one reply, the VolumeInfo.
    const std::uint64_t idB = b.open(silent, false);
    const auto repliesB = b.repliesUntilFinal();
    ASSERT_EQ(repliesB.size(), 1u) << repliesB.back().DebugString();
    EXPECT_EQ(repliesB[0].request_id(), idB);
    EXPECT_TRUE(repliesB[0].has_volume_info());

    // Both waiting on one load: each gets what it asked for.
    const std::uint64_t idA2 = a.open(shared, true);
    const std::uint64_t idB2 = b.open(shared, false);
    expectProgressThenVolumeInfo(a.repliesUntilFinal(), idA2);
    const auto repliesB2 = b.repliesUntilFinal();
    ASSERT_EQ(repliesB2.size(), 1u) << repliesB2.back().DebugString();
    EXPECT_EQ(repliesB2[0].request_id(), idB2);
    EXPECT_TRUE(repliesB2[0].has_volume_info());

    // A resident series: no load, so no progress, even when asked.
    const std::uint64_t idA3 = a.open(silent, true);
    const auto resident = a.repliesUntilFinal();
    ASSERT_EQ(resident.size(), 1u);
    EXPECT_EQ(resident[0].request_id(), idA3);
    EXPECT_TRUE(resident[0].has_volume_info());

    // An id no catalog can hold: one Error, no progress.
    const std::uint64_t idBad = a.open(std::string("bad\x01id"), true);
    const auto bad = a.repliesUntilFinal();
    ASSERT_EQ(bad.size(), 1u);
    EXPECT_EQ(bad[0].request_id(), idBad);
    ASSERT_TRUE(bad[0].has_error());
    EXPECT_EQ(bad[0].error().code(), v1::ERROR_UNKNOWN_SERIES);
}

TEST(ServerLoadProgress, TheClientLibraryHandsItToTheCallback) {
    ServedFolder f("srv-progress-client");
    const std::string uid = "1.2.826.0.1.3680043.8.498.91";
    writeDicomSeries(f.dir.path / "s", 40, uid);
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("progress"));
    std::vector<std::pair<double, std::string>> reports;
    const net::VolumeMeta meta =
        c.openVolume(uid, [&](double fraction, const std::string& stage) { reports.emplace_back(fraction, stage); });
    EXPECT_EQ(meta.series.id, uid);
    ASSERT_GE(reports.size(), 2u);
    for (std::size_t i = 1; i < reports.size(); ++i) EXPECT_GE(reports[i].first, reports[i - 1].first);
    EXPECT_GE(reports.front().first, 0.0);
    EXPECT_EQ(reports.back().first, 1.0);
    EXPECT_EQ(reports.back().second, "loaded on cpu0");
    // Resident now: nothing to report.
    reports.clear();
    c.openVolume(uid, [&](double fraction, const std::string& stage) { reports.emplace_back(fraction, stage); });
    EXPECT_TRUE(reports.empty());
}

TEST(ServerLoadProgress, TheTorsoReportsItsSlicesThrottled) {
    VX_REQUIRE_SHARED_DATA();
    ServedFolder f("srv-progress-torso");
    TestServer& ts = f.withTorso().serve();
    net::Client c(ts.clientOptions("torso-progress"));
    const std::string uid = c.listSeries().at(0).id;
    std::vector<std::pair<double, std::string>> reports;
    c.openVolume(uid, [&](double fraction, const std::string& stage) { reports.emplace_back(fraction, stage); });
    ASSERT_GE(reports.size(), 3u) << "a 134-slice series loads for long enough to report on the way";
    EXPECT_LE(reports.size(), 103u);
    EXPECT_TRUE(std::any_of(reports.begin(), reports.end(),
                            [](const auto& r) { return r.second.rfind("reading slice ", 0) == 0; }));
    for (std::size_t i = 1; i < reports.size(); ++i) EXPECT_GE(reports[i].first, reports[i - 1].first);
    EXPECT_EQ(reports.back().first, 1.0);
}

TEST(ProgressThrottle, PassesTheFirstAndLastAndAtMostOnePer50MsAnd1Percent) {
    server::ProgressThrottle throttle;
    const auto t0 = server::ProgressThrottle::Clock::now();
    std::vector<std::pair<int, double>> passed;  // ms, fraction
    for (int ms = 0; ms <= 2000; ++ms) {
        const double f = std::min(1.0, ms / 2000.0);
        if (throttle.pass(f, t0 + std::chrono::milliseconds(ms))) passed.emplace_back(ms, f);
    }
    ASSERT_GE(passed.size(), 3u);
    EXPECT_EQ(passed.front().first, 0);
    EXPECT_EQ(passed.back().second, 1.0);
    for (std::size_t i = 1; i + 1 < passed.size(); ++i) {
        EXPECT_GE(passed[i].first - passed[i - 1].first, 50);
        EXPECT_GE(passed[i].second - passed[i - 1].second, 0.01 - 1e-12);
    }
    EXPECT_LE(passed.size(), 2000u / 50 + 2);
    // Slow progress: time alone does not pass a report that gained less than 1 %.
    server::ProgressThrottle slow;
    EXPECT_TRUE(slow.pass(0.5, t0));
    EXPECT_FALSE(slow.pass(0.505, t0 + 1s));
    EXPECT_TRUE(slow.pass(0.52, t0 + 2s));
    EXPECT_FALSE(slow.pass(0.6, t0 + 2s + 10ms)) << "nor 8 % within 50 ms";
    EXPECT_TRUE(slow.pass(1.0, t0 + 2s + 20ms)) << "the end always";
}

// ---- validation --------------------------------------------------------------------------------

TEST(Validate, OpenVolumeOrders) {
    v1::OpenVolume o;
    o.set_series_id("1.2.3");
    auto order = server::toOpenOrder(o);
    ASSERT_TRUE(std::holds_alternative<server::OpenOrder>(order));
    EXPECT_EQ(std::get<server::OpenOrder>(order).seriesId, "1.2.3");
    EXPECT_FALSE(std::get<server::OpenOrder>(order).wantProgress) << "progress is opt-in";
    o.set_want_progress(true);
    order = server::toOpenOrder(o);
    ASSERT_TRUE(std::holds_alternative<server::OpenOrder>(order));
    EXPECT_TRUE(std::get<server::OpenOrder>(order).wantProgress);
    for (const std::string& bad : {std::string(), std::string("a\nb"), std::string(300, 'x'), std::string("\x7f")}) {
        o.set_series_id(bad);
        const auto refused = server::toOpenOrder(o);
        ASSERT_TRUE(std::holds_alternative<server::Invalid>(refused)) << bad.size();
        EXPECT_EQ(std::get<server::Invalid>(refused).code, v1::ERROR_UNKNOWN_SERIES);
        EXPECT_FALSE(std::get<server::Invalid>(refused).message.empty());
    }
}

TEST(Wire, ALoadProgressReplyDecodes) {
    v1::Reply r;
    r.set_request_id(9);
    r.mutable_load_progress()->set_fraction(0.25);
    r.mutable_load_progress()->set_stage("reading slice 3/12");
    const auto header = wire::headerBytes();
    const std::string body = r.SerializeAsString();
    std::vector<wire::Bytes> frames{wire::Bytes(header.data(), header.size()),
                                    wire::Bytes(reinterpret_cast<const std::uint8_t*>(body.data()), body.size())};
    const wire::DecodedReply d = wire::decodeReply(frames);
    ASSERT_TRUE(d.ok) << d.message;
    EXPECT_EQ(d.reply.request_id(), 9u);
    ASSERT_TRUE(d.reply.has_load_progress());
    EXPECT_EQ(d.reply.load_progress().fraction(), 0.25);
}

}  // namespace
}  // namespace vx::test
