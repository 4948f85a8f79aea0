// `mcvio config import|check`: bring a calibration into mcvio's YAML, or validate one.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <memory>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"

namespace mcvio::app {

namespace {

struct ConfigArgs {
  std::string input, from = "auto", imu, out;
  std::vector<std::string> set;
  bool all_options = false;
};

std::optional<CalibrationFormat> formatArg(const std::string& from) {
  if (from == "auto") return std::nullopt;
  const auto f = parseCalibrationFormat(from);
  if (!f) throw Error("--from", "unknown format '" + from + "' (auto, mcvio, euroc, kalibr, basalt, vins)");
  return f;
}

Config imported(const ConfigArgs& a) {
  return withSettings(importCalibration(a.input, formatArg(a.from),
                                        a.imu.empty() ? std::nullopt : std::optional<std::filesystem::path>(a.imu)),
                      a.set);
}

void printSummary(const Config& cfg) {
  for (const auto& c : cfg.cameras) {
    const Vec3 p = c.T_body_cam.p();
    fmt::print(stderr, "  {:<6} {}  p_body_cam [{:.4f} {:.4f} {:.4f}] m  time offset {:.6f} s\n", c.name,
               c.makeModel()->describe(), p.x(), p.y(), p.z(), c.time_offset_s);
  }
  fmt::print(stderr, "  imu    {} Hz  gyro {:.3e} rad/s/sqrt(Hz) ({:.3e} walk)  accel {:.3e} m/s^2/sqrt(Hz) ({:.3e} walk)\n",
             cfg.imu.rate_hz, cfg.imu.gyro_noise_density, cfg.imu.gyro_random_walk, cfg.imu.accel_noise_density,
             cfg.imu.accel_random_walk);
}

}  // namespace

void addConfigCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<ConfigArgs>();
  CLI::App* cfg = app.add_subcommand("config", "Import a calibration into mcvio YAML, or check a config");
  cfg->require_subcommand(1);

  CLI::App* imp = cfg->add_subcommand("import", "Convert EuRoC sensor.yaml, Kalibr, basalt or VINS/camodocal files");
  imp->add_option("input", args->input, "dataset folder or calibration file")->required();
  imp->add_option("--from", args->from, "auto, euroc, kalibr, basalt, vins or mcvio")->capture_default_str();
  imp->add_option("--imu", args->imu, "Kalibr imu YAML (noise densities), for --from kalibr");
  imp->add_option("--out", args->out, "write the mcvio YAML here (default: stdout)");
  addSetOption(imp, args->set);
  imp->add_flag("--all-options", args->all_options, "also write every option at its default value");
  commands.push_back({imp, [args] {
                        const Config c = imported(*args);
                        fmt::print(stderr, "imported {} camera(s) from {}\n", c.cameras.size(), args->input);
                        printSummary(c);
                        if (args->out.empty())
                          fmt::print("{}", configToYaml(c, args->all_options));
                        else
                          saveConfig(c, args->out, args->all_options);
                        return 0;
                      }});

  CLI::App* chk = cfg->add_subcommand("check", "Validate an mcvio config (or any importable file) and summarise it");
  chk->add_option("input", args->input, "config file")->required();
  chk->add_option("--from", args->from, "auto, euroc, kalibr, basalt, vins or mcvio")->capture_default_str();
  chk->add_option("--imu", args->imu, "Kalibr imu YAML");
  addSetOption(chk, args->set);
  commands.push_back({chk, [args] {
                        const Config c = imported(*args);
                        fmt::print(stderr, "{}: valid, {} camera(s)\n", args->input, c.cameras.size());
                        printSummary(c);
                        return 0;
                      }});
}

}  // namespace mcvio::app
