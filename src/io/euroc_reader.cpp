#include "mcvio/io/euroc_reader.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <set>

#include "mcvio/core/error.hpp"
#include "mcvio/io/csv.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/rosbag.hpp"
#include "mcvio/io/trajectory_io.hpp"

namespace fs = std::filesystem;

namespace mcvio {

namespace {
// The first `n` items joined by `sep` (after a leading space), and how many more there are: a
// folder of missing images or a broken IMU file would otherwise make one log line of thousands.
std::string firstOf(const std::vector<std::string>& items, std::size_t n, const char* sep, const char* more = "") {
  std::string out;
  for (std::size_t k = 0; k < std::min(n, items.size()); ++k) out += (k ? sep : " ") + items[k];
  if (items.size() > n) out += " ... and " + std::to_string(items.size() - n) + " more" + more;
  return out;
}
}  // namespace

namespace {
// The checks every IMU stream gets, whatever it was read from: stamps increase (else an error
// naming the sample), and glitches beyond the sensor's range are dropped, said in one message.
class ImuStream {
 public:
  ImuStream(std::string source, const ImuConfig* limits) : source_(std::move(source)), limits_(limits) {}
  // `where()` names the sample (a file's line, a bag's message) in an error, `short_where()`
  // in the warning of dropped samples; called only then, as a stream has many samples.
  template <typename Where, typename ShortWhere>
  void add(const ImuSample& s, const Where& where, const ShortWhere& short_where) {
    if ((!out_.empty() || !dropped_.empty()) && s.t <= prev_)
      throw Error(where(), "IMU timestamp " + formatSeconds(s.t) + " s is not after the previous sample's " +
                               formatSeconds(prev_) + " s");
    prev_ = s.t;
    // A glitch (a bit flip, a bus error) is one sample: dropped, its neighbours interpolate
    // across it; a run of them becomes an IMU gap, which the estimator answers with a reset.
    if (limits_) {
      if (std::string why = limits_->implausible(s.gyro, s.accel); !why.empty()) {
        dropped_.push_back(short_where() + " (" + why + ")");
        return;
      }
    }
    out_.push_back(s);
  }
  std::vector<ImuSample> finish(std::string* warning) {
    if (!dropped_.empty()) {
      const std::string msg = source_ + ": " + std::to_string(dropped_.size()) +
                              " IMU sample(s) beyond the sensor's range dropped:" + firstOf(dropped_, 5, "; ");
      if (warning)
        *warning = msg;
      else
        spdlog::warn("{}", msg);
    }
    if (out_.empty()) throw Error(source_, "no IMU samples");
    return std::move(out_);
  }

 private:
  std::string source_;
  const ImuConfig* limits_;
  std::vector<ImuSample> out_;
  std::vector<std::string> dropped_;
  Timestamp prev_ = 0;
};
}  // namespace

std::vector<ImuSample> readEurocImu(const fs::path& csv, const ImuConfig* limits, std::string* warning) {
  TableReader r(csv, TableReader::Separator::Comma);
  ImuStream stream(csv.string(), limits);
  while (r.next()) {
    r.expectFields(7, 7, "t[ns], w xyz, a xyz");
    ImuSample s;
    s.t = r.integer(0, "timestamp [ns]");
    s.gyro = Vec3(r.number(1, "w_x"), r.number(2, "w_y"), r.number(3, "w_z"));
    s.accel = Vec3(r.number(4, "a_x"), r.number(5, "a_y"), r.number(6, "a_z"));
    stream.add(
        s, [&] { return r.where(); }, [&] { return "line " + std::to_string(r.line()); });
  }
  return stream.finish(warning);
}

bool isRosBagPath(const fs::path& path) {
  std::error_code ec;
  return path.extension() == ".bag" || fs::is_regular_file(path, ec);
}

struct EurocDataset::ImageEntry {
  Timestamp t;
  int slot;  // position in cameras_
  std::string source;
  LazyImage::Loader loader;
};

EurocDataset EurocDataset::open(const fs::path& dir, const Config& config, const EurocReaderOptions& options) {
  EurocDataset ds;
  const bool bag = isRosBagPath(dir);
  ds.mav0_ = bag || !fs::exists(dir / "mav0") ? dir : dir / "mav0";
  if (bag ? !fs::is_regular_file(ds.mav0_) : !fs::is_directory(ds.mav0_))
    throw Error(dir.string(), bag ? "bag file not found" : "dataset folder not found");
  ds.config_ = config;
  if (options.cameras.empty()) {
    for (int i = 0; i < static_cast<int>(config.cameras.size()); ++i) ds.cameras_.push_back(i);
  } else {
    for (int c : options.cameras) {
      if (c < 0 || c >= static_cast<int>(config.cameras.size()))
        throw Error(config.source, "camera index " + std::to_string(c) + " out of range (config has " +
                                       std::to_string(config.cameras.size()) + " cameras)");
      ds.cameras_.push_back(c);
    }
  }

  std::vector<ImageEntry> entries;
  const std::string imu_source = bag ? ds.readBag(entries) : ds.readFolder(entries);

  // Group images of different cameras taken within the tolerance into one frame.
  std::stable_sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  for (std::size_t i = 0; i < entries.size();) {
    MultiCameraFrame frame;
    frame.t = entries[i].t;
    frame.images.resize(ds.cameras_.size());
    std::size_t j = i;
    while (j < entries.size() && entries[j].t - frame.t <= options.sync_tolerance && !frame.images[entries[j].slot]) {
      const auto& e = entries[j];
      frame.images[e.slot] = CameraImage{ds.cameras_[e.slot], e.t, LazyImage(e.source, e.loader)};
      ++j;
    }
    ds.frames_.push_back(std::move(frame));
    i = j;
  }
  ds.checkSynchronisation(entries, options.sync_tolerance);

  ds.checkImuCoverage(imu_source);
  const fs::path gt = ds.mav0_ / "state_groundtruth_estimate0" / "data.csv";
  if (!options.groundtruth.empty())
    ds.groundtruth_ = readEurocGroundTruth(options.groundtruth);
  else if (!bag && fs::exists(gt))
    ds.groundtruth_ = readEurocGroundTruth(gt);
  return ds;
}

// EuRoC's ASL layout: mav0/imu0/data.csv, mav0/camK/data.csv and data/*.png.
std::string EurocDataset::readFolder(std::vector<ImageEntry>& entries) {
  const fs::path imu_csv = mav0_ / "imu0" / "data.csv";
  {
    std::string warning;
    imu_ = readEurocImu(imu_csv, &config_.imu, &warning);
    if (!warning.empty()) warn(warning);
  }

  for (std::size_t slot = 0; slot < cameras_.size(); ++slot) {
    const CameraConfig& cam = config_.cameras[cameras_[slot]];
    const fs::path folder = mav0_ / cam.folder;
    const fs::path csv = folder / "data.csv";
    // One directory listing instead of a stat per image.
    std::set<std::string> present;
    if (fs::is_directory(folder / "data"))
      for (const auto& e : fs::directory_iterator(folder / "data")) present.insert(e.path().filename().string());
    TableReader r(csv, TableReader::Separator::Comma);
    std::size_t listed = 0;
    std::vector<std::string> missing_here;
    Timestamp prev = 0;
    while (r.next()) {
      r.expectFields(2, 2, "t[ns], filename");
      const Timestamp t = r.integer(0, "timestamp [ns]");
      if (listed > 0 && t <= prev)
        throw Error(r.where(), "image timestamp " + formatSeconds(t) + " s is not after the previous row's " + formatSeconds(prev) + " s");
      prev = t;
      ++listed;
      const std::string name(r.text(1));
      if (!present.count(name)) {
        missing_here.push_back(cam.folder + "/data/" + name);
        continue;
      }
      // The camera's clock maps to the IMU's by its time offset (t_imu = t_cam + offset).
      const fs::path path = folder / "data" / name;
      entries.push_back({t + fromSeconds(cam.time_offset_s), static_cast<int>(slot), path.string(),
                         [path] { return readImageGray(path); }});
    }
    listed_.push_back(listed);
    if (!missing_here.empty()) {
      // The first ten by name (`mcvio info --json` lists them all).
      warn(csv.string() + " lists " + std::to_string(missing_here.size()) + " image(s) that do not exist, skipped:" +
           firstOf(missing_here, 10, " ", " (mcvio info --json lists them all)"));
      missing_.insert(missing_.end(), missing_here.begin(), missing_here.end());
    }
  }
  return imu_csv.string();
}

// A ROS bag: the IMU's and each camera's topic (the config's, else /imu0 and /NAME/image_raw,
// EuRoC's). Only the messages' stamps are read here; the images are decoded when used.
std::string EurocDataset::readBag(std::vector<ImageEntry>& entries) {
  const std::string name = mav0_.string();
  const std::string imu_topic = config_.imu.topic.empty() ? "/imu0" : config_.imu.topic;
  const std::string imu_source = name + ", topic " + imu_topic;
  // The IMU's samples are decoded as the scan meets them (a compressed chunk is then
  // decompressed once at opening), kept with their message's place, and checked in that
  // order once the scan is done; the images' stamps come from the heads the scan keeps.
  std::vector<std::pair<std::size_t, ImuSample>> samples;
  const auto bag = RosBag::open(
      mav0_, {"sensor_msgs/Imu"},
      [&](const RosBag& b, const RosBag::Connection& c, const RosBag::Message& m, const std::uint8_t* payload) {
        if (c.topic != imu_topic) return;
        samples.emplace_back(static_cast<std::size_t>(&m - b.messages().data()),
                             decodeRosImu(std::vector<std::uint8_t>(payload, payload + m.size), b.where(m)));
      });
  std::stable_sort(samples.begin(), samples.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  ImuStream imu(imu_source, &config_.imu);
  for (std::size_t k = 0; k < samples.size(); ++k)
    imu.add(
        samples[k].second, [&] { return bag->where(bag->messages()[samples[k].first]); },
        [&] { return "message " + std::to_string(k); });
  for (const auto& w : bag->warnings()) warnings_.push_back(w);  // RosBag logged them
  // The connections on `topic`, checked to carry one of `types`; `key` is the config key that
  // names it, `defaulted` whether the topic is that key's default.
  auto topicOf = [&](const std::vector<std::string>& types, const std::string& topic, const std::string& key,
                     bool defaulted) {
    std::vector<std::uint32_t> ids = bag->connectionsOn(topic);
    std::vector<std::string> offered;
    for (const auto& c : bag->connections())
      if (std::find(types.begin(), types.end(), c.type) != types.end() &&
          std::find(offered.begin(), offered.end(), c.topic) == offered.end())
        offered.push_back(c.topic);
    std::sort(offered.begin(), offered.end());
    const std::string kinds = fmt::format("{}", fmt::join(types, " or "));
    if (ids.empty())
      throw Error(name, fmt::format("no topic '{}' ({}{}); the bag's {} topics:{}", topic, key,
                                    defaulted ? " not set, so EuRoC's name" : "", kinds,
                                    offered.empty() ? std::string(" none") : firstOf(offered, 20, ", ")));
    for (const auto id : ids)
      if (const auto& c = bag->connection(id); std::find(types.begin(), types.end(), c.type) == types.end())
        throw Error(name, fmt::format("topic '{}' ({}) carries {}, not {}", topic, key, c.type, kinds));
    return ids;
  };
  auto on = [](const std::vector<std::uint32_t>& ids, std::uint32_t conn) {
    return std::find(ids.begin(), ids.end(), conn) != ids.end();
  };

  topicOf({"sensor_msgs/Imu"}, imu_topic, "imu.topic", config_.imu.topic.empty());
  struct Camera {
    std::string topic;
    std::vector<std::uint32_t> ids;
    Duration offset;
    std::size_t listed = 0;
    Timestamp prev = 0;
  };
  std::vector<Camera> cams;
  for (const int c : cameras_) {
    const CameraConfig& cam = config_.cameras[static_cast<std::size_t>(c)];
    const std::string topic = cam.topic.empty() ? "/" + cam.name + "/image_raw" : cam.topic;
    const std::string key = "cameras[" + std::to_string(c) + "].topic";
    cams.push_back({topic, topicOf({"sensor_msgs/Image", "sensor_msgs/CompressedImage"}, topic, key, cam.topic.empty()),
                    fromSeconds(cam.time_offset_s)});
  }

  for (const auto& m : bag->messages()) {
    for (std::size_t slot = 0; slot < cams.size(); ++slot) {
      Camera& cam = cams[slot];
      if (!on(cam.ids, m.connection)) continue;
      const bool compressed = bag->connection(m.connection).type == "sensor_msgs/CompressedImage";
      // The header's stamp, from the first bytes the scan kept (seq, seconds, nanoseconds).
      const std::string where = bag->where(m);
      const Timestamp t = rosMessageStamp(m, where);
      if (cam.listed > 0 && t <= cam.prev)
        throw Error(where, "image stamp " + formatSeconds(t) + " s is not after the previous image's " +
                               formatSeconds(cam.prev) + " s");
      cam.prev = t;
      ++cam.listed;
      const std::string source = fmt::format("{}, topic {}, image stamped t={} s", name, cam.topic, formatSeconds(t));
      entries.push_back(
          {t + cam.offset, static_cast<int>(slot), source, [bag, m, source, compressed] {
             const auto bytes = bag->read(m);
             return (compressed ? decodeRosCompressedImage(bytes, source) : decodeRosImage(bytes, source)).image;
           }});
    }
  }
  std::string warning;
  imu_ = imu.finish(&warning);
  if (!warning.empty()) warn(warning);
  for (const auto& cam : cams) listed_.push_back(cam.listed);
  return imu_source;
}

// Cameras whose images never fall within the tolerance of the first camera's are grouped
// into frames of one camera each: the run goes on, less accurately (a rig 3 ms out of step
// measured 3.3 cm ATE against 0.6 cm in step). Said at opening, with the offset that would
// put them in step when it is a constant one (hardware-triggered cameras stamped apart).
void EurocDataset::checkSynchronisation(const std::vector<ImageEntry>& entries, Duration tolerance) {
  if (cameras_.size() < 2) return;
  std::vector<std::vector<Timestamp>> times(cameras_.size());
  for (const auto& e : entries) times[static_cast<std::size_t>(e.slot)].push_back(e.t);
  const auto& first = times[0];
  if (first.empty()) return;
  for (std::size_t s = 1; s < times.size(); ++s) {
    if (times[s].empty()) continue;
    std::vector<Duration> dt;
    std::size_t within = 0;
    for (Timestamp t : times[s]) {
      // This camera's stamp minus the nearest stamp of the first camera.
      const auto it = std::lower_bound(first.begin(), first.end(), t);
      Duration d = it != first.end() ? t - *it : std::numeric_limits<Duration>::max();
      if (it != first.begin() && std::abs(t - *(it - 1)) < std::abs(d)) d = t - *(it - 1);
      dt.push_back(d);
      within += std::abs(d) <= tolerance;
    }
    if (2 * within >= times[s].size()) continue;
    std::sort(dt.begin(), dt.end());
    const Duration median = dt[dt.size() / 2], q1 = dt[dt.size() / 4], q3 = dt[(3 * dt.size()) / 4];
    const CameraConfig& cam = config_.cameras[static_cast<std::size_t>(cameras_[s])];
    const CameraConfig& ref = config_.cameras[static_cast<std::size_t>(cameras_[0])];
    std::string msg = fmt::format(
        "camera {}: only {} of its {} images lie within {:.1f} ms of a {} image, so its frames are tracked apart from the "
        "other cameras' (less accurate)",
        cam.name, within, times[s].size(), toSeconds(tolerance) * 1e3, ref.name);
    if (q3 - q1 <= fromMillis(1.0))
      msg += fmt::format("; its stamps are {:.3f} ms off {}'s: if the cameras are triggered together, set its time_offset_s to {:.6f}",
                         toSeconds(median) * 1e3, ref.name, cam.time_offset_s - toSeconds(median));
    else
      msg += fmt::format("; its offsets to {}'s stamps spread over {:.1f} ms (the cameras are not synchronised)", ref.name,
                         toSeconds(q3 - q1) * 1e3);
    warn(msg);
  }
}

// Frames the IMU does not cover cannot be estimated (the estimator declines or resets at
// them); said once here, with the times, rather than discovered as a failure mid-run.
void EurocDataset::checkImuCoverage(const std::string& imu_source) {
  const EstimatorOptions& e = config_.estimator;
  const double max_gap = e.max_imu_gap_s, carried = e.longestCarriedImuGap();
  std::vector<std::string> bridged, resets;
  for (std::size_t k = 1; k < imu_.size(); ++k)
    if (const double gap = toSeconds(imu_[k].t - imu_[k - 1].t); gap > max_gap)
      (gap > carried ? resets : bridged)
          .push_back(fmt::format("{:.3f} s after t={}", gap, formatSeconds(imu_[k - 1].t)));
  if (!bridged.empty())
    warn(
        fmt::format("{}: {} gap(s) longer than estimator.max_imu_gap_s ({:g} s), which the estimator bridges on vision "
                    "where a camera sees enough landmarks (else it resets):",
                    imu_source, bridged.size(), max_gap) +
        firstOf(bridged, 5, "; "));
  if (!resets.empty())
    warn(fmt::format("{}: {} gap(s) longer than estimator.{} ({:g} s), where the estimator will reset:", imu_source,
                     resets.size(), e.longestCarriedImuGapKey(), carried) +
         firstOf(resets, 5, "; "));
  if (frames_.empty()) return;
  const auto before = std::count_if(frames_.begin(), frames_.end(), [&](const auto& f) { return f.t < imu_.front().t; });
  const auto after = std::count_if(frames_.begin(), frames_.end(),
                                   [&](const auto& f) { return toSeconds(f.t - imu_.back().t) > carried; });
  const auto on_vision = std::count_if(frames_.begin(), frames_.end(), [&](const auto& f) {
    const double past = toSeconds(f.t - imu_.back().t);
    return past > max_gap && past <= carried;
  });
  if (before > 0)
    warn(fmt::format(
        "{}: the IMU starts at t={}, {:.3f} s after the first image: {} frame(s) before it cannot be estimated",
        imu_source, formatSeconds(imu_.front().t), toSeconds(imu_.front().t - frames_.front().t), before));
  if (after > 0 || on_vision > 0) {
    std::string what;
    if (on_vision > 0)
      what = fmt::format("{} frame(s) within estimator.max_imu_bridge_s ({:g} s) of it rest on vision alone", on_vision,
                         e.max_imu_bridge_s);
    if (after > 0) what += fmt::format("{}{} frame(s) after it cannot be estimated", what.empty() ? "" : "; ", after);
    warn(fmt::format("{}: the IMU ends at t={}, {:.3f} s before the last image: {}", imu_source,
                     formatSeconds(imu_.back().t), toSeconds(frames_.back().t - imu_.back().t), what));
  }
}

void EurocDataset::warn(const std::string& msg) {
  spdlog::warn("{}", msg);
  warnings_.push_back(msg);
}

std::vector<SensorEvent> EurocDataset::events(EventOrder order) const {
  std::vector<SensorEvent> out;
  out.reserve(imu_.size() + frames_.size());
  std::size_t i = 0, f = 0;
  while (i < imu_.size() || f < frames_.size()) {
    bool imu_next;
    if (f >= frames_.size()) imu_next = true;
    else if (i >= imu_.size()) imu_next = false;
    else if (imu_[i].t <= frames_[f].t) imu_next = true;
    // The sample after the frame's time, before the frame, unless one at or after it was sent.
    else imu_next = order == EventOrder::ImuCoversFrames && (i == 0 || imu_[i - 1].t < frames_[f].t);
    if (imu_next) out.emplace_back(imu_[i++]);
    else out.emplace_back(frames_[f++]);
  }
  return out;
}

double EurocDataset::durationSeconds() const {
  Timestamp lo = imu_.front().t, hi = imu_.back().t;
  if (!frames_.empty()) {
    lo = std::min(lo, frames_.front().t);
    hi = std::max(hi, frames_.back().t);
  }
  return toSeconds(hi - lo);
}

ImageU8Ptr decodeCalibratedImage(const CameraImage& image, const CameraConfig& camera) {
  ImageU8Ptr pixels = image.image.get();
  if (pixels->width != camera.width || pixels->height != camera.height)
    throw Error(image.image.source(), "image is " + std::to_string(pixels->width) + "x" + std::to_string(pixels->height) +
                                          ", camera '" + camera.name + "' is calibrated for " + std::to_string(camera.width) +
                                          "x" + std::to_string(camera.height));
  return pixels;
}

}  // namespace mcvio
