#pragma once
// Importers, so users bring the calibration they have. Every importer returns a validated
// mcvio Config (front-end and estimator options at their defaults) or throws mcvio::Error
// naming the file and key. The body frame is the IMU frame.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/io/config.hpp"

namespace mcvio {

enum class CalibrationFormat { Mcvio, EurocDataset, Kalibr, Basalt, Vins };

std::string_view calibrationFormatName(CalibrationFormat f);
std::optional<CalibrationFormat> parseCalibrationFormat(std::string_view name);

/// Guesses the format from the path and content: a folder is an EuRoC dataset, a .json file
/// is basalt, a YAML file is told apart by its keys.
CalibrationFormat detectCalibrationFormat(const std::filesystem::path& path);

/// An EuRoC/ASL dataset's own sensor.yaml files: `dir` is the dataset root or its mav0/.
/// Cameras are the camK/ folders that hold a sensor.yaml, in index order.
Config importEurocDataset(const std::filesystem::path& dir);

/// Kalibr camchain-imucam YAML (T_cam_imu, or OpenVINS' T_imu_cam) plus the imu YAML for
/// noise densities. Without an imu file the importer fails and says so.
Config importKalibr(const std::filesystem::path& camchain, const std::optional<std::filesystem::path>& imu);

/// basalt calibration JSON (T_imu_cam, intrinsics of type ds/eucm/kb4/pinhole, noise stds).
Config importBasalt(const std::filesystem::path& json);

/// VINS-Mono (camera inline), VINS-Fusion and MCVIO (camK_calib files beside the config,
/// body_T_camK) configs, OpenCV FileStorage YAML with camodocal camera files
/// (PINHOLE, KANNALA_BRANDT, MEI).
Config importVins(const std::filesystem::path& config);

/// Any of the above, format detected unless given; `imu` is used by Kalibr only.
Config importCalibration(const std::filesystem::path& path, std::optional<CalibrationFormat> format = std::nullopt,
                         const std::optional<std::filesystem::path>& imu = std::nullopt);

/// The config of a dataset folder: `config` if given, else DIR/mcvio.yaml if it exists
/// (written by `mcvio simulate`), else the EuRoC sensor.yaml files; then `set`'s keys
/// (withSettings, the command line's `--set`).
Config configForDataset(const std::filesystem::path& dataset, const std::optional<std::filesystem::path>& config,
                        const std::vector<std::string>& set = {});
/// The same with an empty `config` for none (the command line's options).
inline Config configForDataset(const std::filesystem::path& dataset, const std::filesystem::path& config,
                               const std::vector<std::string>& set) {
  return configForDataset(dataset, config.empty() ? std::nullopt : std::optional(config), set);
}

}  // namespace mcvio
