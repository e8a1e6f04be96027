// voxcast convert IN OUT.nrrd: a volume (any readable format) to a gzip NRRD, optionally resampled.
#include "commands.h"
#include "vx/io/volume_io.h"
#include "vx/volume/resample.h"

namespace vx::cli {

Command addConvertCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand("convert",
                                   "Write a volume (a DICOM series, NRRD or NIfTI) as a gzip NRRD in LPS, "
                                   "optionally resampled (trilinear, same box) to other dimensions.");
    auto in = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    auto series = std::make_shared<std::string>();
    auto dims = std::make_shared<std::vector<int>>();
    cmd->add_option("IN", *in, "A DICOM series folder, or a NRRD/NIfTI file")->required();
    cmd->add_option("OUT", *out, "Output file (.nrrd)")->required();
    cmd->add_option("--series", *series, "SeriesInstanceUID, when the folder holds several series");
    cmd->add_option("--resample", *dims, "Resample to W H D first (trilinear; the box is kept)")->expected(3);
    return {cmd, [in, out, series, dims]() {
        LoadCallbacks cb{progressToStderr, warningToStderr};
        Volume v = loadVolume(*in, *series, cb);
        if (!dims->empty()) {
            progressToStderr(0.0, "resampling");
            v = resampleTrilinear(v, {(*dims)[0], (*dims)[1], (*dims)[2]});
        }
        saveNrrd(v, *out);
        progressToStderr(1.0, "wrote " + *out);
        return 0;
    }};
}

}  // namespace vx::cli
