// Writes the fuzz target's seed corpus: one file per kind of request, valid and subtly broken, in the
// fuzz input format (fuzz_frames.h). Run by CTest before the fuzz test, so the seeds follow the schema.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz_frames.h"
#include "wire.h"

namespace v1 = voxcast::v1;

namespace {

std::vector<std::uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }

void write(const std::filesystem::path& dir, const std::string& name, const std::vector<std::vector<std::uint8_t>>& frames) {
    const auto data = vx::fuzz::joinFrames(frames);
    std::ofstream out(dir / name, std::ios::binary);
    out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
}

void writeRequest(const std::filesystem::path& dir, const std::string& name, const v1::Request& r) {
    write(dir, name, {vx::wire::headerBytes(), bytes(r.SerializeAsString())});
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: vx_fuzz_write_seeds DIR\n");
        return 2;
    }
    const std::filesystem::path dir = argv[1];
    std::filesystem::create_directories(dir);
    v1::Request r;
    r.set_request_id(1);
    r.mutable_hello()->set_client_name("seed");
    writeRequest(dir, "hello", r);
    r.Clear();
    r.mutable_list_series();
    writeRequest(dir, "list", r);
    r.Clear();
    r.mutable_open_volume()->set_series_id("1.3.6.1.4.1.14519.5.2.1.302382790855582445722435410442490497846");
    writeRequest(dir, "open", r);
    r.Clear();
    auto& tf = *r.mutable_set_transfer_function();
    tf.set_tf_id(3);
    for (double x : {-1000.0, 100.0, 100.0, 3000.0}) {
        auto* p = tf.add_points();
        p->set_x(x);
        p->set_a(x > 0 ? 0.6 : 0.0);
        p->set_r(x > 0 ? 0.5 : 0.0);
    }
    writeRequest(dir, "tf", r);
    r.Clear();
    auto& q = *r.mutable_render();
    q.set_series_id("nrrd:deca8d5cdddfcb9a");
    const double p[16] = {2, 0, 0, 10, 0, 2, 0, 10, 0, 0, 0.01, 0.5, 0, 0, 0, 1};
    for (double v : p) q.add_projection(v);
    q.set_width(512);
    q.set_height(512);
    q.set_shade(true);
    q.set_preintegrate(true);
    q.set_interactive(true);
    q.set_codec(v1::CODEC_JPEG);
    q.set_quality(85);
    q.add_clip_planes()->set_a(1);
    writeRequest(dir, "render", r);
    q.set_projection(3, std::nan(""));
    writeRequest(dir, "render-nan", r);
    q.set_projection(3, 10);
    q.set_width(100000);
    writeRequest(dir, "render-huge", r);
    r.Clear();
    auto& n = *r.mutable_navigate();
    n.set_series_id("nrrd:deca8d5cdddfcb9a");
    n.set_label(5);
    n.set_width(512);
    n.set_height(384);
    writeRequest(dir, "navigate", r);
    n.set_label(0);
    writeRequest(dir, "navigate-background", r);    r.Clear();
    r.mutable_stats();
    writeRequest(dir, "stats", r);
    r.Clear();
    r.mutable_close()->set_series_id("x");
    writeRequest(dir, "close", r);
    write(dir, "bad-header", {{'V', 'X', 'C', 'P', 9, 0}, {8, 1}});
    write(dir, "three-frames", {vx::wire::headerBytes(), {8, 1}, {1, 2, 3}});
    return 0;
}
