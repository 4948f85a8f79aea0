#include "mcvio/report/svg_plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace mcvio::report {

namespace {

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

std::string tickText(double v, double step) {
  const int decimals = step >= 1 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step))));
  return fmt::format("{:.{}f}", v, decimals);
}

struct Frame {
  double x0, x1, y0, y1;  // data ranges
  int left = 60, right = 16, top = 30, bottom = 44, w = 0, h = 0;
  double px(double x) const { return left + (x - x0) / (x1 - x0) * (w - left - right); }
  double py(double y) const { return h - bottom - (y - y0) / (y1 - y0) * (h - top - bottom); }
};

std::string axes(const Frame& f, const PlotSpec& s) {
  std::string out = fmt::format(R"(<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#999"/>)", f.left, f.top,
                                f.w - f.left - f.right, f.h - f.top - f.bottom);
  const auto xt = niceTicks(f.x0, f.x1, 6), yt = niceTicks(f.y0, f.y1, 5);
  const double xs = xt.size() > 1 ? xt[1] - xt[0] : 1, ys = yt.size() > 1 ? yt[1] - yt[0] : 1;
  for (double x : xt) {
    if (x < f.x0 || x > f.x1) continue;
    out += fmt::format(R"(<line x1="{0:.1f}" y1="{1}" x2="{0:.1f}" y2="{2}" stroke="#eee"/>)", f.px(x), f.top, f.h - f.bottom);
    out += fmt::format(R"(<text x="{:.1f}" y="{}" font-size="11" text-anchor="middle">{}</text>)", f.px(x), f.h - f.bottom + 14,
                       tickText(x, xs));
  }
  for (double y : yt) {
    if (y < f.y0 || y > f.y1) continue;
    out += fmt::format(R"(<line x1="{1}" y1="{0:.1f}" x2="{2}" y2="{0:.1f}" stroke="#eee"/>)", f.py(y), f.left, f.w - f.right);
    out += fmt::format(R"(<text x="{}" y="{:.1f}" font-size="11" text-anchor="end">{}</text>)", f.left - 4, f.py(y) + 4,
                       tickText(y, ys));
  }
  out += fmt::format(R"(<text x="{}" y="18" font-size="13" font-weight="bold">{}</text>)", f.left, escape(s.title));
  out += fmt::format(R"(<text x="{}" y="{}" font-size="11" text-anchor="middle">{}</text>)", (f.left + f.w - f.right) / 2,
                     f.h - 8, escape(s.x_label));
  out += fmt::format(R"svg(<text x="12" y="{0}" font-size="11" text-anchor="middle" transform="rotate(-90 12 {0})">{1}</text>)svg",
                     (f.top + f.h - f.bottom) / 2, escape(s.y_label));
  return out;
}

}  // namespace

std::vector<double> niceTicks(double lo, double hi, int count) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / std::max(1, count);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  const double step = (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * mag;
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

std::string linePlot(const PlotSpec& s, const std::vector<Series>& series) {
  Frame f{std::numeric_limits<double>::max(), -std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
          -std::numeric_limits<double>::max()};
  f.w = s.width;
  f.h = s.height;
  for (const auto& sr : series)
    for (const auto& [x, y] : sr.points) {
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      f.x0 = std::min(f.x0, x), f.x1 = std::max(f.x1, x), f.y0 = std::min(f.y0, y), f.y1 = std::max(f.y1, y);
    }
  if (f.x0 > f.x1) f.x0 = 0, f.x1 = 1, f.y0 = 0, f.y1 = 1;
  if (f.x1 - f.x0 < 1e-9) f.x1 = f.x0 + 1;
  if (f.y1 - f.y0 < 1e-9) f.y1 = f.y0 + 1;
  const double padx = 0.03 * (f.x1 - f.x0), pady = 0.05 * (f.y1 - f.y0);
  f.x0 -= padx, f.x1 += padx, f.y0 -= pady, f.y1 += pady;
  if (s.equal_axes) {
    // Same scale on both axes: grow the range that is too small for its pixels.
    const double sx = (f.x1 - f.x0) / (f.w - f.left - f.right), sy = (f.y1 - f.y0) / (f.h - f.top - f.bottom);
    if (sx > sy) {
      const double c = 0.5 * (f.y0 + f.y1), half = 0.5 * sx * (f.h - f.top - f.bottom);
      f.y0 = c - half, f.y1 = c + half;
    } else {
      const double c = 0.5 * (f.x0 + f.x1), half = 0.5 * sy * (f.w - f.left - f.right);
      f.x0 = c - half, f.x1 = c + half;
    }
  }
  std::string out = fmt::format(R"(<svg xmlns="http://www.w3.org/2000/svg" width="{0}" height="{1}" viewBox="0 0 {0} {1}">)", f.w, f.h);
  out += axes(f, s);
  for (double x : s.vertical_lines)
    if (x >= f.x0 && x <= f.x1) {
      out += fmt::format(R"(<line x1="{0:.1f}" y1="{1}" x2="{0:.1f}" y2="{2}" stroke="#c00" stroke-dasharray="4 3"/>)", f.px(x),
                         f.top, f.h - f.bottom);
      if (!s.vertical_label.empty())
        out += fmt::format(R"(<text x="{:.1f}" y="{}" font-size="10" fill="#c00">{}</text>)", f.px(x) + 3, f.top + 12,
                           escape(s.vertical_label));
    }
  int legend_y = f.top + 14;
  for (const auto& sr : series) {
    std::string pts;
    if (sr.dots) {
      // One path of zero-length round-capped segments: a dot each, ~12 bytes a point.
      const std::size_t stride = std::max<std::size_t>(1, sr.points.size() / 4000);
      for (std::size_t i = 0; i < sr.points.size(); i += stride) {
        const auto& [x, y] = sr.points[i];
        if (std::isfinite(x) && std::isfinite(y)) pts += fmt::format("M{:.1f} {:.1f}h0", f.px(x), f.py(y));
      }
      out += fmt::format(R"(<path fill="none" stroke="{}" stroke-width="2" stroke-linecap="round" d="{}"/>)", sr.color, pts);
    } else {
      // At most ~2000 vertices per line: a browser draws that instantly.
      const std::size_t stride = std::max<std::size_t>(1, sr.points.size() / 2000);
      for (std::size_t i = 0; i < sr.points.size(); i += stride) {
        const auto& [x, y] = sr.points[i];
        if (std::isfinite(x) && std::isfinite(y)) pts += fmt::format("{:.1f},{:.1f} ", f.px(x), f.py(y));
      }
      out += fmt::format(R"(<polyline fill="none" stroke="{}" stroke-width="1.5"{} points="{}"/>)", sr.color,
                         sr.dashed ? R"( stroke-dasharray="5 3")" : "", pts);
    }
    if (!sr.label.empty()) {
      out += fmt::format(R"(<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="{3}" stroke-width="2"/>)", f.w - f.right - 130,
                         legend_y - 4, f.w - f.right - 110, sr.color);
      out += fmt::format(R"(<text x="{}" y="{}" font-size="11">{}</text>)", f.w - f.right - 105, legend_y, escape(sr.label));
      legend_y += 14;
    }
  }
  return out + "</svg>";
}

std::string histogram(const PlotSpec& s, const std::vector<double>& values, int bins, const std::string& color) {
  std::vector<double> v;
  for (double x : values)
    if (std::isfinite(x)) v.push_back(x);
  Frame f{0, 1, 0, 1};
  f.w = s.width;
  f.h = s.height;
  std::string out = fmt::format(R"(<svg xmlns="http://www.w3.org/2000/svg" width="{0}" height="{1}" viewBox="0 0 {0} {1}">)", f.w, f.h);
  if (v.empty()) return out + axes(f, s) + "</svg>";
  std::sort(v.begin(), v.end());
  f.x0 = v.front();
  f.x1 = std::max(v.back(), v.front() + 1e-6);
  std::vector<int> count(static_cast<std::size_t>(bins), 0);
  for (double x : v) ++count[static_cast<std::size_t>(std::min(bins - 1, static_cast<int>((x - f.x0) / (f.x1 - f.x0) * bins)))];
  f.y1 = *std::max_element(count.begin(), count.end()) * 1.08;
  out += axes(f, s);
  const double bw = (f.x1 - f.x0) / bins;
  for (int b = 0; b < bins; ++b) {
    const double x = f.x0 + b * bw;
    const double y = count[static_cast<std::size_t>(b)];
    out += fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}" fill="{}"/>)", f.px(x), f.py(y),
                       std::max(0.5, f.px(x + bw) - f.px(x) - 1), f.py(0) - f.py(y), color);
  }
  const double median = v[v.size() / 2];
  out += fmt::format(R"(<line x1="{0:.1f}" y1="{1}" x2="{0:.1f}" y2="{2}" stroke="#000" stroke-dasharray="3 2"/>)", f.px(median),
                     f.top, f.h - f.bottom);
  out += fmt::format(R"(<text x="{:.1f}" y="{}" font-size="10">median {:.2f}</text>)", f.px(median) + 3, f.top + 12, median);
  return out + "</svg>";
}

}  // namespace mcvio::report
