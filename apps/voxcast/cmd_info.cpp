// voxcast info PATH: a volume's metadata as JSON on stdout.
#include <iostream>

#include "commands.h"
#include "server_options.h"
#include "vx/io/volume_info.h"
#include "vx/io/volume_io.h"

namespace vx::cli {

Command addInfoCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "info",
        "Print a volume's metadata as JSON on stdout: dims [w,h,d], spacing [mm], indexToPatient (16 "
        "numbers, row-major, index -> LPS mm), valueRange [min,max] (HU for CT), scalarType, modality, "
        "seriesInstanceUid, id, description. A folder holding several DICOM series prints {\"series\": "
        "[...]}, one entry per series. Progress and warnings go to stderr. With --server ADDR: the server's "
        "catalog, {\"series\": [{id, seriesInstanceUid, dims, spacing, modality, description, "
        "scalarType}]}, or with --series ID that series' metadata as the server holds it (it opens the "
        "series), with its label map's segments [{label, name, voxelCount, colour, boxMin, boxMax, "
        "centroid, centroidPatient}].");
    auto path = std::make_shared<std::string>();
    auto series = std::make_shared<std::string>();
    auto* pathOption =
        cmd->add_option("PATH", *path, "A DICOM series folder, or a NRRD (.nrrd/.nhdr) or NIfTI (.nii/.nii.gz) file");
    cmd->add_option("--series", *series, "Only this SeriesInstanceUID of a DICOM folder (or id, with --server)");
    auto srv = std::make_shared<ServerClientArgs>();
    addServerClientOptions(cmd, *srv)->excludes(pathOption);
    return {cmd, [path, series, srv]() {
        if (!srv->server.empty()) {
            net::Client client(clientOptions(*srv, "voxcast info"));
            nlohmann::json out;
            auto summary = [](const net::SeriesSummary& s) {
                return nlohmann::json{{"id", s.id},
                                      {"seriesInstanceUid", s.seriesInstanceUid},
                                      {"dims", {s.dims[0], s.dims[1], s.dims[2]}},
                                      {"spacing", {s.spacing.x, s.spacing.y, s.spacing.z}},
                                      {"modality", s.modality},
                                      {"description", s.description},
                                      {"scalarType", s.scalarType}};
            };
            if (series->empty()) {
                out["series"] = nlohmann::json::array();
                for (const auto& s : client.listSeries()) out["series"].push_back(summary(s));
            } else {
                const net::VolumeMeta m = client.openVolume(*series);
                out = summary(m.series);
                nlohmann::json i2p = nlohmann::json::array();
                for (int k = 0; k < 16; ++k) i2p.push_back(m.indexToPatient.m[k / 4][k % 4]);
                out["indexToPatient"] = i2p;
                out["valueRange"] = {m.valueMin, m.valueMax};
                out["device"] = m.device;
                out["segments"] = nlohmann::json::array();
                for (const SegmentStats& g : m.segments)
                    out["segments"].push_back({{"label", g.label},
                                               {"name", g.name},
                                               {"voxelCount", g.voxels},
                                               {"colour", {g.colour.x, g.colour.y, g.colour.z}},
                                               {"boxMin", g.boxMin},
                                               {"boxMax", g.boxMax},
                                               {"centroid", {g.centroid.x, g.centroid.y, g.centroid.z}},
                                               {"centroidPatient", {g.centroidPatient.x, g.centroidPatient.y,
                                                                    g.centroidPatient.z}}});
            }
            std::cout << out.dump(2) << std::endl;
            return 0;
        }
        if (path->empty()) throw std::invalid_argument("info: give PATH (or --server ADDR)");
        LoadCallbacks cb{progressToStderr, warningToStderr};
        nlohmann::json out;
        if (!series->empty()) {
            out = volumeInfoJson(loadVolume(*path, *series, cb));
        } else {
            const std::vector<Volume> volumes = loadVolumes(*path, cb);
            if (volumes.size() == 1) {
                out = volumeInfoJson(volumes.front());
            } else {
                out["series"] = nlohmann::json::array();
                for (const auto& v : volumes) out["series"].push_back(volumeInfoJson(v));
            }
        }
        std::cout << out.dump(2) << std::endl;
        return 0;
    }};
}

}  // namespace vx::cli
