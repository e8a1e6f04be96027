// The render server over real ZeroMQ sockets on loopback (DESIGN.md §8, issue 6): real CT served
// exactly as the local CPU renderer renders it, shared copies, placement by free memory, coalescing,
// eviction, sessions, and CurveZMQ.
#include <cmath>
#include <cstring>
#include <atomic>
#include <random>
#include <thread>

#include <zmq.h>

#include "server_test_util.h"
#include "vx/io/presets.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/net/curve.h"
#include "vx/net/image_codec.h"

namespace vx::test {
namespace {

using Clock = std::chrono::steady_clock;
using server::DeviceSpec;

const nlohmann::json* deviceNamed(const nlohmann::json& stats, const std::string& name) {
    for (const auto& d : stats["devices"])
        if (d["name"] == name) return &d;
    return nullptr;
}

// ---- real CT ----------------------------------------------------------------------------------

TEST(ServerRealCt, RendersTheTorsoExactlyAsTheLocalCpuRenderer) {
    VX_REQUIRE_SHARED_DATA();
    ServedFolder f("srv-torso");
    TestServer& ts = f.withTorso().serve();
    const Volume vol = loadVolume(torsoDicomDir());

    net::Client c(ts.clientOptions("exactness"));
    const auto list = c.listSeries();
    ASSERT_EQ(list.size(), 1u);
    EXPECT_EQ(list[0].seriesInstanceUid, vol.seriesInstanceUid);
    EXPECT_EQ(list[0].id, vol.seriesInstanceUid);
    EXPECT_EQ(list[0].dims, (std::array<int, 3>{512, 512, 134}));
    EXPECT_EQ(list[0].modality, "CT");

    const net::VolumeMeta meta = c.openVolume(vol.seriesInstanceUid);
    for (int i = 0; i < 16; ++i) EXPECT_EQ(meta.indexToPatient.m[i / 4][i % 4], vol.indexToPatient.m[i / 4][i % 4]);
    EXPECT_EQ(meta.valueMin, vol.valueRange()[0]);
    EXPECT_EQ(meta.valueMax, vol.valueRange()[1]);
    EXPECT_EQ(meta.device, "cpu0");

    const TransferFunction tf = TransferFunction::load(findPreset("ct-bone"));
    c.setTransferFunction(7, tf);
    net::RenderRequest q = viewRequest(meta, 80, 64);
    q.tfId = 7;
    q.shade = true;
    q.preintegrate = true;
    q.clipPlanes = {Vec4d(0, 1, 0, -200)};  // keeps y > 200: cuts into the body
    q.interactive = false;
    q.codec = net::Codec::RawFloat;
    const net::RenderResult raw = c.render(q);
    ASSERT_FALSE(raw.superseded);

    CpuRenderer local(vol);
    std::vector<float> expected;
    local.render(localOptions(q), tf, expected);
    ASSERT_EQ(raw.rgba.size(), expected.size());
    EXPECT_EQ(std::memcmp(raw.rgba.data(), expected.data(), expected.size() * sizeof(float)), 0)
        << "the server's float frame differs from the local CpuRenderer's";
    double sum = 0;
    for (float v : expected) sum += v;
    EXPECT_GT(sum, 10.0) << "the test frame is empty; it would prove nothing";

    q.codec = net::Codec::Png;
    const net::RenderResult png = c.render(q);
    EXPECT_EQ(png.rgba8, net::quantizeRgba8(expected));

    q.codec = net::Codec::Jpeg;
    q.interactive = true;
    const net::RenderResult jpg = c.render(q);
    const auto exp8 = net::quantizeRgba8(expected);
    double err = 0;
    for (std::size_t i = 0; i < exp8.size(); i += 4)
        for (std::size_t k = 0; k < 3; ++k) err += std::abs(int(jpg.rgba8[i + k]) - int(exp8[i + k]));
    err /= double(exp8.size() / 4 * 3);
    EXPECT_LT(err, 3.0) << "JPEG quality 90 of the frame strays too far";
    EXPECT_LT(jpg.encodedBytes, png.encodedBytes);

    for (const auto* r : {&raw, &png, &jpg}) {
        EXPECT_GE(r->times.queueMs, 0.0);
        EXPECT_GT(r->times.renderMs, 0.0);
        EXPECT_GE(r->times.encodeMs, 0.0);
        EXPECT_GE(r->times.serverMs, r->times.renderMs);
        EXPECT_GE(r->times.roundTripMs, r->times.serverMs * 0.99);
        EXPECT_EQ(r->device, "cpu0");
    }
}

TEST(ServerRealCt, TwoSessionsOnOneSeriesShareOneCopy) {
    VX_REQUIRE_SHARED_DATA();
    ServedFolder f("srv-share");
    TestServer& ts = f.withTorso().serve();
    net::Client a(ts.clientOptions("a")), b(ts.clientOptions("b"));
    const std::string id = a.listSeries().at(0).id;
    const net::VolumeMeta ma = a.openVolume(id);
    const auto s1 = a.stats();
    const net::VolumeMeta mb = b.openVolume(id);
    const auto s2 = b.stats();
    EXPECT_EQ(ma.device, mb.device);
    const auto* d1 = deviceNamed(s1, "cpu0");
    const auto* d2 = deviceNamed(s2, "cpu0");
    ASSERT_TRUE(d1 && d2);
    EXPECT_EQ((*d2)["resident"].size(), 1u);
    EXPECT_EQ((*d2)["loads"], 1);
    EXPECT_EQ((*d2)["usedBytes"], (*d1)["usedBytes"]) << "the second session must not add a copy";
    EXPECT_GE((*d2)["usedBytes"].get<std::uint64_t>(), 512ull * 512 * 134 * 2);
    EXPECT_EQ(s2["seriesSessions"][id], 2);
    EXPECT_EQ(s2["sessions"], 2);
    // Both render from it.
    for (net::Client* c : {&a, &b}) {
        net::RenderRequest q = viewRequest(ma, 32, 32);
        EXPECT_FALSE(c->render(q).superseded);
    }
    EXPECT_EQ((*deviceNamed(a.stats(), "cpu0"))["loads"], 1);
    // One closes: the copy stays for the other.
    a.close(id);
    const auto s3 = b.stats();
    EXPECT_EQ(s3["seriesSessions"][id], 1);
    EXPECT_EQ((*deviceNamed(s3, "cpu0"))["resident"].size(), 1u);
}

TEST(ServerRealCt, LabelMapsGiveTheSeriesItsSegments) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-labels");
    TestServer& ts = f.withAbdomen().serve();
    net::Client c(ts.clientOptions());
    const auto list = c.listSeries();
    ASSERT_EQ(list.size(), 1u) << "the label map is not a series of its own\n" << ts.log.dump();
    const auto meta = c.openVolume(list[0].id);
    ASSERT_FALSE(meta.segments.empty()) << ts.log.dump();
    EXPECT_EQ(meta.segments[0].label, 1);
    EXPECT_EQ(meta.segments[0].name, "spleen");
}

// ---- generated volumes: scheduling, placement, cache, sessions ---------------------------------

TEST(ServerScheduling, ABurstOfInteractiveFramesCoalescesAndTheLastIsRendered) {
    ServedFolder f("srv-burst");
    f.withBalls(1);
    f.cfg.testRenderDelayMs = 50;  // each render takes ≥ 50 ms, so the burst finds the device busy
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    constexpr int kBurst = 50;
    std::vector<std::uint64_t> ids;
    for (int i = 0; i < kBurst; ++i) {
        net::RenderRequest q = viewRequest(meta, 24, 24);
        q.projection = projectionForNamedView(NamedView{double(i), 10, 1}, meta.series.dims, meta.indexToPatient, 24, 24);
        ids.push_back(c.sendRender(q));
    }
    int frames = 0, superseded = 0;
    std::map<std::uint64_t, net::RenderResult> byId;
    for (int i = 0; i < kBurst; ++i) {
        net::RenderResult r = c.receiveRender(120000);
        if (r.superseded) {
            ++superseded;
            EXPECT_GT(r.supersededBy, r.requestId) << "replaced only by a newer request";
        } else {
            ++frames;
            EXPECT_EQ(r.width, 24);
        }
        byId[r.requestId] = std::move(r);
    }
    EXPECT_EQ(frames + superseded, kBurst);
    EXPECT_EQ(byId.size(), std::size_t(kBurst)) << "every request answered exactly once";
    EXPECT_LE(frames, kBurst / 5) << "a burst must coalesce into far fewer renders";
    EXPECT_GE(frames, 1);
    ASSERT_TRUE(byId.count(ids.back()));
    EXPECT_FALSE(byId[ids.back()].superseded) << "the latest camera is always rendered";
    const auto st = c.stats();
    EXPECT_EQ(st["superseded"], superseded);
    EXPECT_EQ(st["devices"][0]["renders"], frames);
    EXPECT_EQ(st["devices"][0]["batches"], 0) << "the CPU device renders one frame at a time";
}

TEST(ServerScheduling, StillFramesAreNeverDropped) {
    ServedFolder f("srv-still");
    f.withBalls(1);
    f.cfg.testRenderDelayMs = 5;
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    for (int i = 0; i < 12; ++i) {
        net::RenderRequest q = viewRequest(meta, 16, 16);
        q.interactive = i % 3 == 0;  // interleaved interactive frames may go; stills may not
        q.codec = q.interactive ? net::Codec::Jpeg : net::Codec::Png;
        c.sendRender(q);
    }
    int stills = 0;
    for (int i = 0; i < 12; ++i) {
        const net::RenderResult r = c.receiveRender(120000);
        if (r.codec == net::Codec::Png && !r.superseded) ++stills;
    }
    EXPECT_EQ(stills, 8);
}

TEST(ServerScheduling, ManyClientsAtOnceWithGarbageBetweenThem) {
    ServedFolder f("srv-many");
    f.withBalls(2);
    DeviceSpec a, b;
    a.threads = b.threads = 1;
    f.cfg.devices = {a, b};
    TestServer& ts = f.serve();
    std::vector<std::string> ids;
    {
        net::Client c(ts.clientOptions());
        for (const auto& s : c.listSeries()) ids.push_back(s.id);
    }
    ASSERT_EQ(ids.size(), 2u);
    std::atomic<int> frames{0}, failures{0};
    std::atomic<bool> done{false};
    std::vector<std::thread> threads;
    for (int t = 0; t < 6; ++t) {
        threads.emplace_back([&, t] {
            try {
                net::Client c(ts.clientOptions("client" + std::to_string(t)));
                const auto meta = c.openVolume(ids[std::size_t(t % 2)]);
                for (int i = 0; i < 8; ++i) {
                    net::RenderRequest q = viewRequest(meta, 20 + t, 18);
                    q.interactive = i % 2 == 0;
                    q.codec = i % 3 == 0 ? net::Codec::Png : net::Codec::Jpeg;
                    const auto r = c.render(q);
                    if (!r.superseded && r.width == 20 + t && r.rgba8.size() == std::size_t((20 + t) * 18 * 4)) ++frames;
                    else ++failures;
                }
            } catch (const std::exception& e) {
                ++failures;
                ADD_FAILURE() << e.what();
            }
        });
    }
    std::thread garbage([&] {
        net::Client c(ts.clientOptions("garbage"));
        std::mt19937 rng(9);
        while (!done) {
            std::vector<std::vector<std::uint8_t>> noise(1 + rng() % 3, std::vector<std::uint8_t>(rng() % 64));
            for (auto& fr : noise)
                for (auto& x : fr) x = std::uint8_t(rng());
            c.exchangeRaw(noise, 2000);
        }
    });
    for (auto& t : threads) t.join();
    done = true;
    garbage.join();
    EXPECT_EQ(failures.load(), 0);
    EXPECT_EQ(frames.load(), 48) << "a lone client's frame is never superseded";
    net::Client c(ts.clientOptions());
    const auto st = c.stats();
    EXPECT_GT(st["errors"].get<int>(), 0);
    int resident = 0;
    for (const auto& d : st["devices"]) resident += int(d["resident"].size());
    EXPECT_EQ(resident, 2) << "each series loaded once, shared by its three sessions";
}

TEST(ServerPlacement, ACpuNamedTwiceSharesItsDefaultBudget) {
    // The default budget of one CPU device, then of two entries of it (--devices cpu,cpu).
    const auto budgets = [](std::vector<DeviceSpec> devices) {
        ServedFolder f("srv-shared-cpu");
        f.cfg.devices = std::move(devices);
        net::Client c(f.serve().clientOptions());
        std::vector<std::pair<std::string, std::uint64_t>> out;
        const auto st = c.stats();
        for (const auto& d : st["devices"]) out.emplace_back(d["name"], d["budgetBytes"].get<std::uint64_t>());
        return out;
    };
    const auto one = budgets({DeviceSpec{}});
    ASSERT_EQ(one.size(), 1u);
    const auto two = budgets(server::parseDeviceList("cpu,cpu"));
    ASSERT_EQ(two.size(), 2u);
    EXPECT_EQ(two[0].first, "cpu0");
    EXPECT_EQ(two[1].first, "cpu1");
    EXPECT_EQ(two[0].second, one[0].second / 2) << "each entry gets half, not the whole";
    EXPECT_EQ(two[1].second, one[0].second / 2);
    // A budget given explicitly stays as given.
    DeviceSpec given;
    given.budgetBytes = 40u << 20;
    const auto explicitly = budgets({given, given});
    EXPECT_EQ(explicitly[0].second, std::uint64_t(40u << 20));
    EXPECT_EQ(explicitly[1].second, std::uint64_t(40u << 20));
}

TEST(ServerPlacement, OpensGoToTheDeviceWithTheMostFreeMemory) {
    ServedFolder f("srv-place");
    f.withBalls(5, {128, 128, 64});  // 2 MiB of voxels each, ≈ 11 MiB with the gradient volume and tables
    DeviceSpec small, large;
    small.budgetBytes = 36u << 20;
    small.name = "small";
    large.budgetBytes = 48u << 20;
    large.name = "large";
    f.cfg.devices = {small, large};
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    const auto list = c.listSeries();
    ASSERT_EQ(list.size(), 5u);
    std::vector<std::string> placed;
    for (const auto& s : list) {
        const auto before = c.stats();
        std::string expected;
        std::int64_t bestFree = -1;
        for (const auto& d : before["devices"]) {
            const std::int64_t free = d["budgetBytes"].get<std::int64_t>() - d["usedBytes"].get<std::int64_t>();
            if (free > bestFree) bestFree = free, expected = d["name"];
        }
        const auto meta = c.openVolume(s.id);
        EXPECT_EQ(meta.device, expected) << "series " << s.id;
        placed.push_back(meta.device);
    }
    EXPECT_EQ(placed[0], "large") << "the first series goes to the larger budget";
    EXPECT_NE(std::count(placed.begin(), placed.end(), "small"), 0) << "the smaller device gets used once it has more room";
    // A series already resident is never placed again.
    const auto again = c.openVolume(list[0].id);
    EXPECT_EQ(again.device, placed[0]);
    const auto st = c.stats();
    int resident = 0;
    for (const auto& d : st["devices"]) resident += int(d["resident"].size());
    EXPECT_EQ(resident, 5);
}

TEST(ServerCache, EvictsTheLeastRecentlyUsedAndReloadsOnDemand) {
    ServedFolder f("srv-evict");
    f.withBalls(3, {128, 128, 64});
    DeviceSpec cpu;
    // Two series fit (2 MiB + pyramid + 8 MiB gradient volume + 1 MiB tables each), not three.
    cpu.budgetBytes = 24u << 20;
    f.cfg.devices = {cpu};
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    const auto list = c.listSeries();
    ASSERT_EQ(list.size(), 3u);
    const auto a = c.openVolume(list[0].id);
    const auto b = c.openVolume(list[1].id);
    EXPECT_FALSE(c.render(viewRequest(a, 16, 16)).superseded);  // a is now more recent than b
    const auto c3 = c.openVolume(list[2].id);                    // evicts b
    auto st = c.stats();
    auto resident = st["devices"][0]["resident"];
    EXPECT_EQ(resident.size(), 2u);
    EXPECT_EQ(std::count(resident.begin(), resident.end(), list[1].id), 0) << st.dump();
    EXPECT_EQ(st["devices"][0]["evictions"], 1);
    EXPECT_LE(st["devices"][0]["usedBytes"].get<std::uint64_t>(), st["devices"][0]["budgetBytes"].get<std::uint64_t>());
    // b is still open for this session: rendering it reloads it (evicting a, now the oldest).
    EXPECT_FALSE(c.render(viewRequest(b, 16, 16)).superseded);
    st = c.stats();
    resident = st["devices"][0]["resident"];
    EXPECT_EQ(std::count(resident.begin(), resident.end(), list[1].id), 1);
    EXPECT_EQ(std::count(resident.begin(), resident.end(), list[0].id), 0);
    EXPECT_EQ(st["devices"][0]["loads"], 4);
    EXPECT_TRUE(ts.log.contains("evicted " + list[1].id));
    EXPECT_FALSE(c.render(viewRequest(c3, 16, 16)).superseded);
}

TEST(ServerCache, ASeriesLargerThanEveryBudgetIsRefusedClearly) {
    ServedFolder f("srv-toolarge");
    f.withBalls(1, {128, 128, 64});
    DeviceSpec cpu;
    cpu.budgetBytes = 1u << 20;
    f.cfg.devices = {cpu};
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    try {
        c.openVolume(c.listSeries().at(0).id);
        FAIL() << "expected ERROR_NO_MEMORY";
    } catch (const net::ServerError& e) {
        EXPECT_EQ(e.codeName(), "ERROR_NO_MEMORY");
    }
    c.ping();
}

TEST(ServerSessions, AVanishedClientIsFreedAfterTheTimeoutAndAClientReconnects) {
    ServedFolder f("srv-timeout");
    f.withBalls(1);
    f.cfg.sessionTimeoutS = 0.6;
    TestServer& ts = f.serve();
    std::string id;
    {
        // A client that says Hello, opens a series and then goes silent (its socket stays open).
        net::Client quiet(ts.clientOptions("quiet"));
        id = quiet.listSeries().at(0).id;
        quiet.openVolume(id);
        net::Client other(ts.clientOptions("other"));
        EXPECT_EQ(other.stats()["seriesSessions"][id], 1);
        const auto deadline = Clock::now() + std::chrono::seconds(20);
        while (!ts.log.contains("timed out") && Clock::now() < deadline) {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        EXPECT_TRUE(ts.log.contains("session 1 ended: timed out")) << ts.log.dump();
        // The silent client's next request finds its session gone; the library restores it.
        const auto meta = quiet.openVolume(id);
        EXPECT_FALSE(quiet.render(viewRequest(meta, 16, 16)).superseded);
        EXPECT_TRUE(ts.log.contains("started by 'quiet'"));
    }
}

TEST(ServerSessions, AClientSurvivesAServerRestart) {
    ServedFolder f("srv-restart");
    f.withBalls(1);
    f.cfg.listen = {"ipc://" + (f.dir.path / "sock").string()};
    auto first = std::make_unique<TestServer>(f.cfg);
    net::ClientOptions opts = first->clientOptions("survivor");
    opts.timeoutMs = 5000;
    net::Client c(opts);
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    const TransferFunction tf({{-1000, 0, 0, 0, 0}, {1000, 0.8, 0.8, 0.6, 0.4}});
    c.setTransferFunction(5, tf);
    net::RenderRequest q = viewRequest(meta, 16, 16);
    q.tfId = 5;
    q.codec = net::Codec::RawFloat;
    const auto before = c.render(q);
    first.reset();  // the server goes away…
    TestServer second(f.cfg);  // …and a new one comes up on the same endpoint
    const auto after = c.render(q);  // the library restores the session: Hello, open, TF 5
    EXPECT_EQ(after.rgba, before.rgba);
    EXPECT_TRUE(second.log.contains("started by 'survivor'"));
    EXPECT_TRUE(second.log.contains("opened " + meta.series.id));
}

TEST(ServerSecurity, CurveAcceptsAListedKeyAndRefusesAnUnlistedOne) {
    if (!net::curveAvailable()) GTEST_SKIP() << "this libzmq has no CurveZMQ";
    ServedFolder f("srv-curve");
    f.withBalls(1);
    const net::CurveKeyPair serverKeys = net::generateCurveKeyPair();
    const net::CurveKeyPair listed = net::generateCurveKeyPair();
    const net::CurveKeyPair unlisted = net::generateCurveKeyPair();
    f.cfg.curveSecretKey = serverKeys.secretKey;
    f.cfg.curveAllowedClients = {listed.publicKey};
    TestServer& ts = f.serve();

    net::ClientOptions ok = ts.clientOptions("listed");
    ok.serverPublicKey = serverKeys.publicKey;
    ok.clientSecretKey = listed.secretKey;
    net::Client good(ok);
    EXPECT_EQ(good.hello().major, 1);
    EXPECT_EQ(good.listSeries().size(), 1u);

    net::ClientOptions bad = ok;
    bad.clientName = "unlisted";
    bad.clientSecretKey = unlisted.secretKey;
    bad.timeoutMs = 700;
    bad.reconnectAttempts = 0;
    net::Client refused(bad);
    try {
        refused.hello();
        FAIL() << "an unlisted key must be refused";
    } catch (const net::RefusedError& e) {
        EXPECT_NE(std::string(e.what()).find("refused this client's CurveZMQ key"), std::string::npos) << e.what();
    } catch (const net::TimeoutError&) {
        // Acceptable where the monitor event comes late: the server never answered either way.
    }
    EXPECT_TRUE(ts.log.contains("curve: refused client key " + unlisted.publicKey)) << ts.log.dump();

    net::ClientOptions plain = ts.clientOptions("plain");
    plain.timeoutMs = 700;
    plain.reconnectAttempts = 0;
    net::Client noCurve(plain);
    EXPECT_ANY_THROW(noCurve.hello()) << "a plain client gets nothing from a CurveZMQ server";
    EXPECT_EQ(good.listSeries().size(), 1u) << "the listed client is served throughout";
}

TEST(ServerSecurity, PlainTcpOffLoopbackNeedsCurveOrInsecure) {
    ServedFolder f("srv-remote");
    f.withBalls(1);
    f.cfg.listen = {"tcp://0.0.0.0:0"};
    EXPECT_THROW(server::Server s(f.cfg), std::invalid_argument);
}

TEST(ServerTransport, ServesOverIpc) {
    ServedFolder f("srv-ipc");
    f.withBalls(1);
    f.cfg.listen = {"ipc://" + (f.dir.path / "sock").string()};
    TestServer& ts = f.serve();
    EXPECT_EQ(ts.endpoint.rfind("ipc://", 0), 0u);
    net::Client c(ts.clientOptions());
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    EXPECT_FALSE(c.render(viewRequest(meta, 16, 16)).superseded);
}

}  // namespace
}  // namespace vx::test
