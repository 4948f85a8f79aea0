// `mcvio report`: one self-contained HTML page for a run folder.
#include <fmt/format.h>

#include <fstream>
#include <memory>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/report/report.hpp"

namespace mcvio::app {

namespace {

struct ReportArgs {
  std::string run, groundtruth, out;
};

int runReport(const ReportArgs& a) {
  const std::string html = report::renderHtml(
      a.run, a.groundtruth.empty() ? std::nullopt : std::optional<std::filesystem::path>(a.groundtruth));
  const std::filesystem::path out = a.out.empty() ? std::filesystem::path(a.run) / "report.html" : std::filesystem::path(a.out);
  std::ofstream f(out);
  if (!(f << html)) throw Error(out.string(), "cannot write the report");
  fmt::print("report: {}\n", out.string());
  return 0;
}

}  // namespace

void addReportCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand("report", "Write an HTML report (inline SVG plots) for a `mcvio run --out` folder");
  sub->add_option("--run", args->run, "run output folder")->required();
  sub->add_option("--groundtruth", args->groundtruth, "ground truth (default: the run's dataset's, if any)");
  sub->add_option("--out", args->out, "HTML file (default: RUN/report.html)");
  commands.push_back({sub, [args] { return runReport(*args); }});
}

}  // namespace mcvio::app
