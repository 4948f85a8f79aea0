#pragma once
// Minimal SVG charts for the HTML report: line plots with axes and ticks, histograms.
// Output is self-contained SVG text (no scripts, no external resources).
#include <string>
#include <utility>
#include <vector>

namespace mcvio::report {

struct Series {
  std::string label, color;
  std::vector<std::pair<double, double>> points;
  bool dashed = false;
  bool dots = false;  ///< a scatter of unconnected points (at most ~4000 drawn) instead of a line
};

struct PlotSpec {
  std::string title, x_label, y_label;
  int width = 560, height = 320;
  bool equal_axes = false;                 ///< same metres per pixel on x and y (map views)
  std::vector<double> vertical_lines;      ///< x positions (e.g. the initialisation time)
  std::string vertical_label;
};

/// A spec with the common fields set (the rest default).
inline PlotSpec plotSpec(std::string title, std::string x_label, std::string y_label, int width, int height,
                         bool equal_axes = false) {
  PlotSpec s;
  s.title = std::move(title);
  s.x_label = std::move(x_label);
  s.y_label = std::move(y_label);
  s.width = width;
  s.height = height;
  s.equal_axes = equal_axes;
  return s;
}

std::string linePlot(const PlotSpec& spec, const std::vector<Series>& series);
/// Histogram of `values` in `bins` bins between their min and max (median marked).
std::string histogram(const PlotSpec& spec, const std::vector<double>& values, int bins, const std::string& color);
/// "Nice" tick positions covering [lo, hi] (about `count` of them).
std::vector<double> niceTicks(double lo, double hi, int count);

}  // namespace mcvio::report
