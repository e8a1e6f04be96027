// Segments over the protocol (issue 8, protocol 1.2): the server loads a series' label map with it,
// reports its segments' statistics in VolumeInfo, renders hidden labels and segment TFs exactly as
// the local CpuRenderer does, refuses every bad segment field with an Error, and keeps one copy for
// sessions of different visibility. On the real abdomen CT and its 31-label map, over loopback.
#include <dcmtk/config/osconfig.h>  // must come first among DCMTK's headers
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include <atomic>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <sstream>
#include <thread>
#include <zmq.hpp>

#include "batching.h"
#include "old_server.h"
#include "server_test_util.h"
#include "validate.h"
#include "voxcast.pb.h"
#include "vx/io/dicom_seg.h"
#include "vx/io/presets.h"
#include "vx/net/protocol.h"
#include "vx/volume/segment_stats.h"
#include "wire.h"

namespace vx::test {
namespace {

namespace v1 = voxcast::v1;

constexpr std::uint32_t kSpleen = 1, kLiver = 5, kStomach = 6;

/// The abdomen CT and its label map, as the local renderer takes them.
struct Abdomen {
    Volume ct, labels;
    Abdomen() : ct(loadVolume(abdomenDicomDir())), labels(loadLabelMap(abdomenLabels(), ct)) {}
};

const Abdomen& abdomen() {
    static const Abdomen a;
    return a;
}

/// label → name, read from labels.csv here (label,name,voxels,mean_HU), nothing shared with the
/// server.
std::map<int, std::string> namesOfTheTable() {
    std::ifstream in(abdomenLabelTable());
    std::string line;
    std::getline(in, line);
    std::map<int, std::string> out;
    while (std::getline(in, line)) {
        std::stringstream row(line);
        std::string label, name;
        std::getline(row, label, ',');
        std::getline(row, name, ',');
        out[std::stoi(label)] = name;
    }
    return out;
}

const nlohmann::json& cpu0(const nlohmann::json& stats) { return stats["devices"][0]; }

/// A frame TF, a liver TF of its own, and the request that uses them (stored as 7 and 8).
struct SegmentFrame {
    TransferFunction tf = TransferFunction::load(findPreset("ct-soft-tissue"));
    TransferFunction liver{
        {{-100, 0, 0, 0, 0}, {60, 0.08, 0.08, 0.02, 0.0}, {200, 0.3, 0.3, 0.1, 0.0}}, 1.0, "liver"};
    net::RenderRequest request(const net::VolumeMeta& meta) const {
        net::RenderRequest q = viewRequest(meta, 96, 80);
        q.tfId = 7;
        q.shade = true;
        q.preintegrate = true;
        q.hiddenLabels = {kSpleen, kStomach};
        q.segmentTfs = {{kLiver, 8}};
        q.interactive = false;
        q.codec = net::Codec::RawFloat;
        return q;
    }
    void store(net::Client& c) const {
        c.setTransferFunction(7, tf);
        c.setTransferFunction(8, liver);
    }
    /// What the local CpuRenderer renders for `q`.
    std::vector<float> local(const net::RenderRequest& q) const {
        CpuRenderer r(abdomen().ct);
        r.setLabels(abdomen().labels);
        RenderOptions o = localOptions(q);
        if (!q.segmentTfs.empty()) o.segmentTfs = {{int(kLiver), liver}};
        std::vector<float> out;
        r.render(o, tf, out);
        return out;
    }
};

bool sameFloats(const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(ServerSegments, OpenVolumeReportsTheLabelMapsStatisticsAndTheTablesNames) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-stats");
    TestServer& ts = f.withAbdomen().serve();
    net::Client c(ts.clientOptions("stats"));
    const std::string id = c.listSeries().at(0).id;
    const net::VolumeMeta meta = c.openVolume(id);

    std::vector<SegmentStats> expected = segmentStatistics(abdomen().labels);
    readLabelNames(abdomenLabelTable(), expected);
    ASSERT_EQ(expected.size(), 31u);
    ASSERT_EQ(meta.segments.size(), expected.size()) << ts.log.dump();
    const auto names = namesOfTheTable();
    for (std::size_t i = 0; i < expected.size(); ++i) {
        const SegmentStats &got = meta.segments[i], &want = expected[i];
        EXPECT_EQ(got.label, want.label);
        EXPECT_EQ(got.name, names.at(want.label)) << "the name of labels.csv";
        EXPECT_EQ(got.voxels, want.voxels) << want.name;
        EXPECT_EQ(got.boxMin, want.boxMin) << want.name;
        EXPECT_EQ(got.boxMax, want.boxMax) << want.name;
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(got.centroid[k], want.centroid[k]) << want.name;
            EXPECT_EQ(got.centroidPatient[k], want.centroidPatient[k]) << want.name;
            EXPECT_EQ(got.colour[k], want.colour[k]) << want.name;
        }
    }
    EXPECT_EQ(meta.segments[0].name, "spleen");

    // Resident now: the same segments, and the cache holds the label volume beside the CT.
    const net::VolumeMeta again = c.openVolume(id);
    ASSERT_EQ(again.segments.size(), meta.segments.size());
    EXPECT_EQ(again.segments.back().voxels, meta.segments.back().voxels);
    const auto st = c.stats();
    EXPECT_GE(cpu0(st)["usedBytes"].get<std::uint64_t>(),
              abdomen().ct.sizeBytes() + abdomen().labels.voxelCount());
    EXPECT_TRUE(ts.log.contains("has the label map labels.nrrd (names from labels.csv)"))
        << ts.log.dump();
}

TEST(ServerSegments, ADicomSegInItsOwnFolderIsTheSeriesLabelMapWithItsSegmentNames) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-dicom");
    // The CT and, in a folder of its own (as archives keep them), a SEG of its 31 labels whose
    // names differ from labels.csv, so that the names seen can only have come from the SEG.
    fs::create_directory_symlink(abdomenDicomDir(), f.dir.path / "ct");
    std::vector<SegmentStats> segs = segmentStatistics(abdomen().labels);
    for (SegmentStats& s : segs) s.name = "organ " + std::to_string(s.label);
    fs::create_directories(f.dir.path / "seg");
    saveDicomSeg(abdomen().labels, abdomenDicomDir(), f.dir.path / "seg" / "organs.dcm", segs);
    // A SEG of another series is ignored with a reason, and never becomes a series itself.
    fs::create_directories(f.dir.path / "other");
    saveDicomSeg(abdomen().labels, abdomenDicomDir(), f.dir.path / "other" / "stranger.dcm", segs);
    {
        DcmFileFormat ff;
        ASSERT_TRUE(ff.loadFile((f.dir.path / "other" / "stranger.dcm").c_str()).good());
        DcmItem* ref = nullptr;
        ASSERT_TRUE(
            ff.getDataset()->findAndGetSequenceItem(DCM_ReferencedSeriesSequence, ref, 0).good());
        ASSERT_TRUE(
            ref->putAndInsertString(DCM_SeriesInstanceUID, "1.2.826.0.1.3680043.9.9999.1").good());
        ASSERT_TRUE(ff.saveFile((f.dir.path / "other" / "stranger.dcm").c_str()).good());
    }
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("dicom-seg"));
    const auto series = c.listSeries();
    ASSERT_EQ(series.size(), 1u) << ts.log.dump();
    const net::VolumeMeta meta = c.openVolume(series[0].id);
    const std::vector<SegmentStats> expected = segmentStatistics(abdomen().labels);
    ASSERT_EQ(meta.segments.size(), expected.size()) << ts.log.dump();
    for (std::size_t i = 0; i < expected.size(); ++i) {
        EXPECT_EQ(meta.segments[i].label, expected[i].label);
        EXPECT_EQ(meta.segments[i].voxels, expected[i].voxels) << "the SEG holds the same voxels";
        EXPECT_EQ(meta.segments[i].name, "organ " + std::to_string(expected[i].label))
            << "the SEG's name";
    }
    EXPECT_TRUE(ts.log.contains("has the segmentation organs.dcm (DICOM SEG)")) << ts.log.dump();
    EXPECT_TRUE(
        ts.log.contains("stranger.dcm ignored: it references no DICOM series of the catalog"))
        << ts.log.dump();
    // Hiding a segment of the SEG renders as the local renderer does with the NRRD's labels.
    SegmentFrame sf;
    sf.store(c);
    net::RenderRequest q = sf.request(meta);
    q.segmentTfs.clear();
    const net::RenderResult r = c.render(q);
    EXPECT_TRUE(sameFloats(r.rgba, sf.local(q))) << "hidden labels of the SEG";
}

TEST(ServerSegments, ABrokenOrASecondDicomSegIsLoggedAndIgnored) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-bad");
    fs::create_directory_symlink(abdomenDicomDir(), f.dir.path / "ct");
    fs::create_directories(f.dir.path / "seg");
    const fs::path good = f.dir.path / "seg" / "organs.dcm";
    saveDicomSeg(abdomen().labels, abdomenDicomDir(), good);
    // Scanned before it (paths in order): the same SEG cut short, its header whole but its frames
    // not, which the scan files as a SEG of the CT and which then fails to load; after it, a copy.
    fs::create_directories(f.dir.path / "broken");
    {
        std::ifstream in(good, std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
        std::ofstream(f.dir.path / "broken" / "cut.dcm", std::ios::binary)
            .write(bytes.data(), std::streamsize(bytes.size() * 6 / 10));
    }
    fs::copy_file(good, f.dir.path / "seg" / "organs_again.dcm");
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("dicom-seg-bad"));
    const auto series = c.listSeries();
    ASSERT_EQ(series.size(), 1u) << ts.log.dump();
    const net::VolumeMeta meta = c.openVolume(series[0].id);
    EXPECT_EQ(meta.segments.size(), segmentStatistics(abdomen().labels).size()) << ts.log.dump();
    EXPECT_TRUE(ts.log.contains("catalog: DICOM SEG ignored: ")) << ts.log.dump();
    EXPECT_TRUE(ts.log.contains("cut.dcm")) << ts.log.dump();
    EXPECT_TRUE(ts.log.contains("has the segmentation organs.dcm (DICOM SEG)")) << ts.log.dump();
    EXPECT_TRUE(ts.log.contains("organs_again.dcm ignored: ")) << ts.log.dump();
    EXPECT_TRUE(ts.log.contains("has the segmentation organs.dcm already")) << ts.log.dump();
}

TEST(ServerSegments, HiddenLabelsAndASegmentTfRenderExactlyAsTheLocalCpuRenderer) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-exact");
    TestServer& ts = f.withAbdomen().serve();
    net::Client c(ts.clientOptions("exact"));
    const net::VolumeMeta meta = c.openVolume(c.listSeries().at(0).id);
    const SegmentFrame frame;
    frame.store(c);
    const net::RenderRequest q = frame.request(meta);
    const net::RenderResult got = c.render(q);
    ASSERT_FALSE(got.superseded);
    const std::vector<float> expected = frame.local(q);
    EXPECT_TRUE(sameFloats(got.rgba, expected))
        << "the server's float frame differs from the local CpuRenderer's";

    // The segment fields were applied, not ignored: without them the frame differs.
    net::RenderRequest plain = q;
    plain.hiddenLabels.clear();
    plain.segmentTfs.clear();
    const net::RenderResult all = c.render(plain);
    EXPECT_TRUE(sameFloats(all.rgba, frame.local(plain)));
    EXPECT_FALSE(sameFloats(all.rgba, got.rgba))
        << "hiding organs and a liver TF must change the frame";
    // The background too may be hidden: with label 0 and every organ but the liver hidden, only the
    // liver's own TF draws.
    net::RenderRequest liverOnly = q;
    liverOnly.hiddenLabels = {0};
    for (const SegmentStats& s : meta.segments)
        if (std::uint32_t(s.label) != kLiver)
            liverOnly.hiddenLabels.push_back(std::uint32_t(s.label));
    const net::RenderResult liver = c.render(liverOnly);
    EXPECT_TRUE(sameFloats(liver.rgba, frame.local(liverOnly)));
    double sum = 0;
    for (float v : liver.rgba) sum += v;
    EXPECT_GT(sum, 1.0) << "the liver shows";
}

TEST(ServerSegments, EachBadSegmentFieldGetsAnErrorAndTheSessionKeepsWorking) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-bad");
    f.withAbdomen().withLabelledBall("other", {24, 20, 16}, 1);
    fs::remove(f.dir.path / "other" / "ball_labels.nrrd");  // a series without a label map
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("bad"));
    std::string abdomenId, plainId;
    for (const auto& s : c.listSeries())
        (s.modality == "CT" && s.dims[2] == 20 ? abdomenId : plainId) = s.id;
    ASSERT_FALSE(abdomenId.empty());
    ASSERT_FALSE(plainId.empty());
    const net::VolumeMeta meta = c.openVolume(abdomenId);
    const net::VolumeMeta plainMeta = c.openVolume(plainId);
    EXPECT_TRUE(plainMeta.segments.empty());
    const SegmentFrame frame;
    frame.store(c);
    c.setTransferFunction(
        9, TransferFunction({{-1000, 0, 0, 0, 0}, {1000, 0.2, 0.2, 0.2, 0.2}}, 2.0, "2 mm"));
    net::RenderRequest good = frame.request(meta);
    good.codec = net::Codec::Png;
    good.width = good.height = 24;

    struct Case {
        const char* what;
        std::function<void(net::RenderRequest&)> edit;
        const char* code;
        const char* says;
    };
    const std::vector<Case> cases = {
        {"a label not in the map", [](auto& q) { q.hiddenLabels = {200}; },
         "ERROR_INVALID_ARGUMENT", "label 200 is not in"},
        {"a segment TF for a label not in the map",
         [](auto& q) {
             q.segmentTfs = {{3, 8}};
         },
         "ERROR_INVALID_ARGUMENT", "label 3 is not in"},
        {"a label hidden twice",
         [](auto& q) {
             q.hiddenLabels = {kLiver, kSpleen, kLiver};
         },
         "ERROR_INVALID_ARGUMENT", "twice"},
        {"a label with two TFs",
         [](auto& q) {
             q.segmentTfs = {{kLiver, 8}, {kLiver, 7}};
         },
         "ERROR_INVALID_ARGUMENT", "two transfer functions"},
        {"an unknown tf id",
         [](auto& q) {
             q.segmentTfs = {{kLiver, 99}};
         },
         "ERROR_UNKNOWN_TF", "id 99"},
        {"another unit distance",
         [](auto& q) {
             q.segmentTfs = {{kLiver, 9}};
         },
         "ERROR_INVALID_ARGUMENT", "unit_distance"},
        {"segments in a MIP", [](auto& q) { q.mode = net::Mode::Maximum; },
         "ERROR_INVALID_ARGUMENT", "MODE_COMPOSITE"},
        {"too many hidden labels",
         [](auto& q) {
             q.hiddenLabels.clear();
             for (std::uint32_t i = 0; i <= std::uint32_t(net::kMaxSegmentEntries); ++i)
                 q.hiddenLabels.push_back(i);
         },
         "ERROR_INVALID_ARGUMENT", "At most 256"},
        {"too many segment TFs",
         [](auto& q) {
             q.segmentTfs.assign(std::size_t(net::kMaxSegmentEntries) + 1,
                                 net::SegmentTfId{kLiver, 8});
         },
         "ERROR_INVALID_ARGUMENT", "At most 256"},
        {"segments of a series without a label map", [&](auto& q) { q.seriesId = plainId; },
         "ERROR_INVALID_ARGUMENT", "has no label map"},
    };
    for (const Case& k : cases) {
        net::RenderRequest q = good;
        k.edit(q);
        try {
            c.render(q);
            ADD_FAILURE() << k.what << ": rendered instead of an Error";
        } catch (const net::ServerError& e) {
            EXPECT_EQ(e.codeName(), k.code) << k.what << ": " << e.what();
            EXPECT_NE(std::string(e.what()).find(k.says), std::string::npos)
                << k.what << ": " << e.what();
        }
        const net::RenderResult ok = c.render(good);  // the session goes on
        EXPECT_EQ(ok.rgba8.size(), 24u * 24u * 4u) << "after " << k.what;
    }
    EXPECT_EQ(c.stats()["errors"], int(cases.size()));
}

TEST(ServerSegments, TwoSessionsOfDifferentVisibilityShareOneCopyAndGetTheirOwnImages) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-seg-share");
    TestServer& ts = f.withAbdomen().serve();
    net::Client a(ts.clientOptions("a")), b(ts.clientOptions("b"));
    const std::string id = a.listSeries().at(0).id;
    const net::VolumeMeta ma = a.openVolume(id);
    const auto before = a.stats();
    const net::VolumeMeta mb = b.openVolume(id);
    EXPECT_EQ(mb.segments.size(), ma.segments.size());
    const SegmentFrame frame;
    frame.store(a);
    frame.store(b);
    const net::RenderRequest qa =
        frame.request(ma);  // spleen and stomach hidden, the liver its own TF
    net::RenderRequest qb = frame.request(mb);
    qb.hiddenLabels = {kLiver};  // the liver hidden, the rest as the frame TF draws it
    qb.segmentTfs.clear();
    // Both queued at once: the device takes them one after the other.
    a.sendRender(qa);
    b.sendRender(qb);
    const net::RenderResult ra = a.receiveRender(120000), rb = b.receiveRender(120000);
    EXPECT_TRUE(sameFloats(ra.rgba, frame.local(qa))) << "session a got another visibility's image";
    EXPECT_TRUE(sameFloats(rb.rgba, frame.local(qb))) << "session b got another visibility's image";
    EXPECT_FALSE(sameFloats(ra.rgba, rb.rgba));
    const auto after = b.stats();
    EXPECT_EQ(cpu0(after)["loads"], 1);
    EXPECT_EQ(cpu0(after)["resident"].size(), 1u);
    EXPECT_EQ(cpu0(after)["usedBytes"], cpu0(before)["usedBytes"])
        << "the second session adds no copy";
    EXPECT_EQ(after["seriesSessions"][id], 2);
}

// ---- what carries segments: validation, batching, the client's version check --------------------

TEST(ServerSegments, TheOrderIsSortedSoThatEqualRequestsCompareEqual) {
    std::vector<SegmentStats> segments(3);
    segments[0].label = 2;
    segments[1].label = 4;
    segments[2].label = 9;
    v1::Render r;
    for (std::uint32_t l : {9u, 0u, 2u}) r.add_hidden_labels(l);
    for (auto [l, id] : {std::pair{4u, 3u}, std::pair{2u, 5u}}) {
        auto* t = r.add_segment_tfs();
        t->set_label(l);
        t->set_tf_id(id);
    }
    const auto order = server::toSegmentOrder(r, &segments);
    ASSERT_TRUE(std::holds_alternative<server::SegmentOrder>(order))
        << std::get<server::Invalid>(order).message;
    const auto& o = std::get<server::SegmentOrder>(order);
    EXPECT_EQ(o.hiddenLabels, (std::vector<int>{0, 2, 9}));
    EXPECT_EQ(o.tfIds, (std::vector<std::pair<int, std::uint32_t>>{{2, 5}, {4, 3}}));
    // Nothing asked: nothing to check, whatever the series.
    EXPECT_TRUE(std::holds_alternative<server::SegmentOrder>(
        server::toSegmentOrder(v1::Render{}, nullptr)));
}

TEST(ServerSegments, FramesOfDifferentSegmentsNeverShareALaunch) {
    server::RenderJob a;
    a.seriesId = "s";
    a.tf = std::make_shared<const TransferFunction>(
        std::vector<TfPoint>{{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}});
    a.options.width = a.options.height = 64;
    a.options.hiddenLabels = {0, 3};
    const auto liver = std::make_shared<const TransferFunction>(
        std::vector<TfPoint>{{0, 0.5, 0.5, 0, 0}, {1, 0.5, 0.5, 0, 0}});
    a.segmentTfs = {{5, liver}};
    server::RenderJob b = a;
    b.options.projection.m[0][3] = 7;  // another camera: batchable
    EXPECT_TRUE(server::batchable(a, b));
    b.options.hiddenLabels = {0};
    EXPECT_FALSE(server::batchable(a, b)) << "other hidden labels";
    b = a;
    b.segmentTfs.clear();
    EXPECT_FALSE(server::batchable(a, b)) << "no segment TF";
    b.segmentTfs = {{6, liver}};
    EXPECT_FALSE(server::batchable(a, b)) << "the TF on another label";
    b.segmentTfs = {{5, std::make_shared<const TransferFunction>(*liver)}};
    EXPECT_FALSE(server::batchable(a, b))
        << "another TF object (the frontend shares one per content)";
    b = a;
    b.options.width = 32;
    EXPECT_FALSE(server::batchable(a, b)) << "a launch renders one image size";
    b = a;
    b.options.skip = false;
    EXPECT_FALSE(server::batchable(a, b)) << "a launch skips or not";
}

TEST(ServerBatching, FramesOfSeveralTfsShareALaunchUpToTheLimitButOneTfOverALabelVolume) {
    auto tfOf = [](double a) {
        return std::make_shared<const TransferFunction>(std::vector<TfPoint>{{0, 0, 0, 0, 0}, {1, a, a, a, a}});
    };
    server::RenderJob first;
    first.seriesId = "s";
    first.tf = tfOf(0.1);
    first.options.width = first.options.height = 64;
    server::RenderBatch batch{first};
    server::RenderJob other = first;
    other.tf = tfOf(0.2);
    EXPECT_TRUE(server::batchable(first, other)) << "per-frame tables: another TF shares the launch";
    EXPECT_TRUE(server::joins(batch, other, 8));
    EXPECT_FALSE(server::joins(batch, other, 1)) << "the batch is full";
    for (std::size_t k = 1; k < CudaRenderer::kMaxTfsPerBatch; ++k) {
        server::RenderJob j = first;
        j.tf = tfOf(0.1 + 0.1 * double(k));
        batch.push_back(j);
    }
    server::RenderJob fifth = first;
    fifth.tf = tfOf(0.9);
    EXPECT_FALSE(server::joins(batch, fifth, 64)) << "a launch holds at most kMaxTfsPerBatch TFs";
    EXPECT_TRUE(server::joins(batch, batch.back(), 64)) << "one of the batch's TFs joins";
    server::RenderJob elsewhere = other;
    elsewhere.seriesId = "t";
    EXPECT_FALSE(server::batchable(first, elsewhere)) << "one series per launch";
    first.labelled = other.labelled = true;
    EXPECT_FALSE(server::batchable(first, other)) << "a label volume's segment tables are built from one TF";
    other.tf = first.tf;
    EXPECT_TRUE(server::batchable(first, other));
}

TEST(ServerSegments, TheClientSendsNoSegmentsToAServerThatWouldIgnoreThem) {
    OldServer old(1);
    net::ClientOptions o;
    o.address = old.endpoint;
    o.timeoutMs = 20000;
    net::Client c(o);
    EXPECT_EQ(c.hello().minor, 1);
    net::RenderRequest q;
    q.seriesId = "s";
    q.width = q.height = 8;
    q.hiddenLabels = {5};
    EXPECT_THROW(c.render(q), std::invalid_argument);
    q.hiddenLabels.clear();
    q.segmentTfs = {{5, 1}};
    EXPECT_THROW(c.sendRender(q), std::invalid_argument);
    EXPECT_EQ(old.renders.load(), 0) << "nothing reached the old server";
}

}  // namespace
}  // namespace vx::test
