// voxcast seg-export LABELS CT_SERIES_DIR OUT.dcm: a label map on a CT's grid as a DICOM SEG.
#include "commands.h"
#include "vx/io/dicom_seg.h"
#include "vx/io/volume_io.h"
#include "vx/volume/segment_stats.h"

namespace vx::cli {

Command addSegExportCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "seg-export",
        "Write a label map (NRRD/NIfTI, or a DICOM SEG) on the grid of a CT series as a "
        "binary DICOM SEG referencing that series: one segment per label, one frame per "
        "segment and slice that holds it (docs/SEGMENTS.md).");
    struct Args {
        std::string labels, ct, out, names, series;
    };
    auto a = std::make_shared<Args>();
    cmd->add_option("LABELS", a->labels,
                    "Label map on the CT's grid (uint8/uint16 NRRD or NIfTI, or a DICOM SEG)")
        ->required();
    cmd->add_option("CT_SERIES_DIR", a->ct, "The DICOM folder of the CT series the labels are on")
        ->required();
    cmd->add_option("OUT", a->out, "Output DICOM SEG file")->required();
    cmd->add_option(
        "--names", a->names,
        "Segment names and colours from a CSV with columns label,name[,r,g,b] (the shared data's "
        "labels.csv) [default: a SEG input's own names, else 'label N' and generated colours]");
    cmd->add_option("--series", a->series,
                    "SeriesInstanceUID, when the folder holds several series");
    return {cmd, [a]() {
                LoadCallbacks cb{progressToStderr, warningToStderr};
                const Volume ct = loadVolume(a->ct, a->series, cb);
                std::vector<LabelName> names;
                const Volume labels = loadLabelMap(a->labels, ct, cb, &names);
                std::vector<SegmentStats> stats = segmentStatistics(labels);
                applyLabelNames(names, stats);
                if (!a->names.empty()) readLabelNames(a->names, stats);
                saveDicomSeg(labels, a->ct, a->out, stats, ct.seriesInstanceUid, cb);
                return 0;
            }};
}

}  // namespace vx::cli
