#pragma once
// Datasets with N cameras and one IMU, in either of two forms:
//   - an EuRoC / ASL folder: mav0/camK/data.csv + data/*.png, mav0/imu0/data.csv,
//     mav0/state_groundtruth_estimate0/data.csv;
//   - a ROS 1 bag (a file): sensor_msgs/Image or CompressedImage per camera, sensor_msgs/Imu
//     (topics from the config, else EuRoC's /camK/image_raw and /imu0), stamped by their headers.
// The reader gives one time-ordered stream of IMU samples and multi-camera frames; images are
// decoded lazily. Cameras are grouped into one frame when their stamps lie within a tolerance.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/core/sensor.hpp"
#include "mcvio/io/config.hpp"

namespace mcvio {

struct EurocReaderOptions {
  /// Images of different cameras closer in time than this belong to one frame.
  Duration sync_tolerance = fromMillis(2.0);
  /// Camera indices to read (into config.cameras); empty = all.
  std::vector<int> cameras;
  /// Ground truth in EuRoC's state_groundtruth_estimate0 CSV to use instead of the folder's
  /// own (a bag carries none); empty = the folder's, if it has one.
  std::filesystem::path groundtruth;
};

class EurocDataset {
 public:
  /// Reads the CSV files (not the images). Files listed in a data.csv but absent on disk are
  /// dropped with a warning naming them, and so are IMU samples beyond config.imu's ranges;
  /// malformed rows, timestamps that do not increase and non-numeric fields throw mcvio::Error
  /// with file and line. IMU gaps longer than estimator.max_imu_gap_s and frames before the
  /// first or after the last IMU sample are warned of (warnings()), with their times.
  /// A bag (a file, see isRosBagPath) gets the same checks with the bag, topic and message
  /// named, and has no ground truth.
  static EurocDataset open(const std::filesystem::path& dir, const Config& config, const EurocReaderOptions& options = {});

  const std::filesystem::path& root() const { return mav0_; }
  const Config& config() const { return config_; }
  /// Cameras in this stream (their indices in config().cameras).
  const std::vector<int>& cameras() const { return cameras_; }
  const std::vector<ImuSample>& imu() const { return imu_; }
  const std::vector<MultiCameraFrame>& frames() const { return frames_; }
  const std::vector<GroundTruthState>& groundTruth() const { return groundtruth_; }
  bool hasGroundTruth() const { return !groundtruth_.empty(); }
  /// Images listed per camera and images actually present.
  std::size_t listedImages(int camera_slot) const { return listed_.at(camera_slot); }
  const std::vector<std::string>& missingImages() const { return missing_; }
  const std::vector<std::string>& warnings() const { return warnings_; }

  /// How frames and IMU samples are merged: `Time` in time order (at equal stamps the IMU
  /// sample first), what a live system receives; `ImuCoversFrames` holds each frame back until
  /// the first IMU sample at or after its time, so that whoever processes the events in order
  /// can integrate the gyro up to the image — what `mcvio run` waits for before it tracks a
  /// frame. They differ where the camera's clock is off the IMU's grid (a 24.5 Hz camera with a
  /// 200 Hz IMU): in time order such a frame has no rotation from its last frame.
  enum class EventOrder { Time, ImuCoversFrames };
  std::vector<SensorEvent> events(EventOrder order = EventOrder::Time) const;
  double durationSeconds() const;

 private:
  std::filesystem::path mav0_;
  Config config_;
  std::vector<int> cameras_;
  std::vector<ImuSample> imu_;
  std::vector<MultiCameraFrame> frames_;
  std::vector<GroundTruthState> groundtruth_;
  std::vector<std::size_t> listed_;
  std::vector<std::string> missing_, warnings_;

  struct ImageEntry;
  void warn(const std::string& msg);  // logged and kept in warnings()
  // Each fills imu_, listed_ and the images' entries, and returns the IMU's name for messages.
  std::string readFolder(std::vector<ImageEntry>& entries);
  std::string readBag(std::vector<ImageEntry>& entries);
  void checkImuCoverage(const std::string& imu_source);
  void checkSynchronisation(const std::vector<ImageEntry>& entries, Duration tolerance);
};

/// Whether `dataset` names a ROS bag rather than a dataset folder: a file, or a name ending
/// in .bag.
bool isRosBagPath(const std::filesystem::path& dataset);

/// Decodes a dataset image and checks it has its camera's calibrated size; throws
/// mcvio::Error naming the file otherwise (a reader skips such an image, the others go on).
ImageU8Ptr decodeCalibratedImage(const CameraImage& image, const CameraConfig& camera);

/// Reads an IMU data.csv (t[ns], w xyz [rad/s], a xyz [m/s^2]); stamps must increase. With
/// `limits`, samples beyond its ranges (ImuConfig::implausible) are dropped and, if any were,
/// one message names the file, the count and the first lines: stored in `warning` if given,
/// else logged.
std::vector<ImuSample> readEurocImu(const std::filesystem::path& csv, const ImuConfig* limits = nullptr,
                                    std::string* warning = nullptr);

}  // namespace mcvio
