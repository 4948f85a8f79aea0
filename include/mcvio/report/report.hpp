#pragma once
// `mcvio report`: one self-contained HTML page for a run folder (no network; plots as inline
// SVG): the summary figures, top and side views of the estimate and the ground truth, the
// error over time, per-stage timing histograms, features per camera over time, and the
// moment of initialisation (and of any reset).
#include <filesystem>
#include <optional>
#include <string>

namespace mcvio::report {

/// Renders the page. Ground truth: `groundtruth` if given, else the run's dataset (from
/// summary.json) when it has one. Throws mcvio::Error naming a missing or malformed file.
std::string renderHtml(const std::filesystem::path& run_dir, const std::optional<std::filesystem::path>& groundtruth);

}  // namespace mcvio::report
