// voxcast phantom --out FILE.nrrd: writes the generated CT phantom, for machines without real data.
#include <iostream>

#include "commands.h"
#include "vx/io/volume_io.h"
#include "vx/volume/phantom.h"

namespace vx::cli {

Command addPhantomCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand("phantom",
                                   "Write a CT-like phantom (air, fat, soft tissue, organs, lungs, contrast "
                                   "vessels, spine, ribs, couch, noise; int16 HU, LPS) as a gzip NRRD.");
    auto out = std::make_shared<std::string>();
    auto opts = std::make_shared<PhantomOptions>();
    cmd->add_option("--out", *out, "Output file (.nrrd)")->required();
    cmd->add_option("--dims", opts->dims, "Dimensions W H D")->capture_default_str();
    cmd->add_option("--seed", opts->seed, "Noise seed")->capture_default_str();
    return {cmd, [out, opts]() {
        for (int n : opts->dims)
            if (n < 2 || n > 2048) throw std::invalid_argument("phantom dimensions must be within 2…2048");
        progressToStderr(0.0, "generating phantom");
        const Volume v = makeCtPhantom(*opts);
        saveNrrd(v, *out);
        progressToStderr(1.0, "wrote " + *out);
        return 0;
    }};
}

}  // namespace vx::cli
