// voxcast info PATH: a volume's metadata as JSON on stdout.
#include <iostream>

#include "commands.h"
#include "vx/io/volume_info.h"
#include "vx/io/volume_io.h"

namespace vx::cli {

Command addInfoCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "info",
        "Print a volume's metadata as JSON on stdout: dims [w,h,d], spacing [mm], indexToPatient (16 "
        "numbers, row-major, index -> LPS mm), valueRange [min,max] (HU for CT), scalarType, modality, "
        "seriesInstanceUid, id, description. A folder holding several DICOM series prints {\"series\": "
        "[...]}, one entry per series. Progress and warnings go to stderr.");
    auto path = std::make_shared<std::string>();
    auto series = std::make_shared<std::string>();
    cmd->add_option("PATH", *path, "A DICOM series folder, or a NRRD (.nrrd/.nhdr) or NIfTI (.nii/.nii.gz) file")
        ->required();
    cmd->add_option("--series", *series, "Only this SeriesInstanceUID of a DICOM folder");
    return {cmd, [path, series]() {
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
