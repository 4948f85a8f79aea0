// `mcvio info`: what a dataset holds, checked: cameras and calibration, frames, IMU, ground
// truth, missing and (with --check-images) undecodable images; of a bag without a config,
// its topics.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/rosbag.hpp"
#include "progress.hpp"

namespace mcvio::app {

namespace {

struct InfoArgs {
  std::string dataset, config;
  std::vector<int> cameras;
  std::vector<std::string> set;
  bool check_images = false, json = false;
};

// A bag without a config: its topics, so that the config's can be chosen.
int bagTopics(const InfoArgs& a) {
  const auto bag = RosBag::open(a.dataset);
  struct Topic {
    std::string type;
    std::size_t messages = 0;
    Timestamp first = 0, last = 0;
  };
  std::map<std::string, Topic> topics;
  for (const auto& c : bag->connections()) topics[c.topic].type = c.type;
  for (const auto& m : bag->messages()) {
    // A message whose connection record was lost with a damaged chunk has no topic.
    const RosBag::Connection* c = bag->findConnection(m.connection);
    Topic& t = topics[c ? c->topic : "(connection " + std::to_string(m.connection) + ", no record)"];
    if (t.messages++ == 0) t.first = m.record_time;
    t.last = m.record_time;
  }
  auto rate = [](const Topic& t) { return t.messages > 1 ? (t.messages - 1) / toSeconds(t.last - t.first) : 0.0; };
  if (a.json) {
    nlohmann::json j;
    j["dataset"] = a.dataset;
    for (const auto& [name, t] : topics)
      j["topics"].push_back({{"topic", name}, {"type", t.type}, {"messages", t.messages}, {"rate_hz", rate(t)}});
    j["warnings"] = bag->warnings();
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("bag       {} ({} messages)\n", a.dataset, bag->messages().size());
  for (const auto& [name, t] : topics)
    fmt::print("  {:<32} {:<28} {:>8} messages {:>8.1f} Hz\n", name, t.type, t.messages, rate(t));
  fmt::print(
      "A bag holds no calibration: pass --config FILE to read it as a dataset (cameras[i].topic and imu.topic "
      "choose the topics; EuRoC's /camK/image_raw and /imu0 when unset).\n");
  return 0;
}

int runInfo(const InfoArgs& a) {
  if (a.config.empty() && isRosBagPath(a.dataset)) return bagTopics(a);
  const Config cfg = configForDataset(a.dataset, std::filesystem::path(a.config), a.set);
  EurocReaderOptions opt;
  opt.cameras = a.cameras;
  const EurocDataset ds = EurocDataset::open(a.dataset, cfg, opt);

  std::vector<std::string> corrupt;
  if (a.check_images) {
    std::size_t total = 0, done = 0;
    for (const auto& f : ds.frames()) total += f.count();
    Progress progress("decoding images", total, !a.json);
    for (const auto& f : ds.frames()) {
      for (const auto& im : f.images) {
        if (!im) continue;
        try {
          decodeCalibratedImage(*im, cfg.cameras[static_cast<std::size_t>(im->camera)]);
        } catch (const Error& e) {
          corrupt.push_back(e.what());
          spdlog::warn("{}", e.what());
        }
        im->image.release();
        progress.update(++done);
      }
    }
    progress.finish();
  }

  nlohmann::json j;
  j["dataset"] = ds.root().string();
  j["config"] = cfg.source;
  j["duration_s"] = ds.durationSeconds();
  j["imu"] = {{"samples", ds.imu().size()},
              {"rate_hz", ds.imu().size() > 1 ? (ds.imu().size() - 1) / toSeconds(ds.imu().back().t - ds.imu().front().t) : 0.0}};
  j["frames"] = ds.frames().size();
  j["groundtruth_states"] = ds.groundTruth().size();
  for (std::size_t s = 0; s < ds.cameras().size(); ++s) {
    const auto& c = cfg.cameras[ds.cameras()[s]];
    std::size_t present = 0;
    for (const auto& f : ds.frames()) present += f.images[s].has_value();
    j["cameras"].push_back({{"name", c.name},
                            {"model", c.makeModel()->describe()},
                            {"rate_hz", c.rate_hz},
                            {"p_body_cam", {c.T_body_cam.p().x(), c.T_body_cam.p().y(), c.T_body_cam.p().z()}},
                            {"images_listed", ds.listedImages(static_cast<int>(s))},
                            {"images_present", present}});
  }
  j["missing_images"] = ds.missingImages();
  j["warnings"] = ds.warnings();  // missing images, IMU samples dropped, frames the IMU does not cover
  if (a.check_images) j["corrupt_images"] = corrupt;
  if (a.json) {
    fmt::print("{}\n", j.dump(2));
    return corrupt.empty() ? 0 : 1;
  }
  fmt::print("dataset   {}\nconfig    {}\nduration  {:.2f} s\n", ds.root().string(), cfg.source, ds.durationSeconds());
  fmt::print("imu       {} samples, {:.1f} Hz\n", ds.imu().size(), j["imu"]["rate_hz"].get<double>());
  fmt::print("frames    {} multi-camera frames\n", ds.frames().size());
  for (const auto& c : j["cameras"])
    fmt::print("  {:<6} {}  {}/{} images\n", c["name"].get<std::string>(), c["model"].get<std::string>(),
               c["images_present"].get<std::size_t>(), c["images_listed"].get<std::size_t>());
  fmt::print("truth     {} ground-truth states\n", ds.groundTruth().size());
  if (!ds.missingImages().empty()) fmt::print("missing   {} listed images do not exist (see warning)\n", ds.missingImages().size());
  if (!ds.warnings().empty()) fmt::print("warnings  {} (logged above)\n", ds.warnings().size());
  if (a.check_images) fmt::print("decoding  {} corrupt image(s) (undecodable, or not the calibrated size)\n", corrupt.size());
  return corrupt.empty() ? 0 : 1;
}

}  // namespace

void addInfoCommand(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<InfoArgs>();
  CLI::App* sub = app.add_subcommand(
      "info", "Summarise and check a dataset (EuRoC/ASL folder or ROS bag; a bag without --config: its topics)");
  sub->add_option("--dataset", args->dataset, "dataset folder (containing mav0/), or a ROS bag (with --config)")
      ->required();
  sub->add_option("--config", args->config, "calibration/config file (default: DATASET/mcvio.yaml or the sensor.yaml files)");
  addSetOption(sub, args->set);
  sub->add_option("--cameras", args->cameras, "camera indices to read, e.g. 0,1 (default: all)")->delimiter(',');
  sub->add_flag("--check-images", args->check_images, "decode every image and report the ones that fail");
  sub->add_flag("--json", args->json, "print one JSON object on stdout");
  commands.push_back({sub, [args] { return runInfo(*args); }});
}

}  // namespace mcvio::app
