// Calibration import (`mcvio config import`): Kalibr camchains, Basalt JSON and VINS YAML on
// any bytes; the first byte chooses the format. An imported config must pass validate(),
// since `config import` writes it for `mcvio run` to read.
#include "fuzz_support.hpp"
#include "mcvio/io/calibration_import.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const mcvio::CalibrationFormat kFormats[] = {mcvio::CalibrationFormat::Kalibr,
                                                      mcvio::CalibrationFormat::Basalt, mcvio::CalibrationFormat::Vins};
  static const char* kExtensions[] = {".yaml", ".json", ".yaml"};
  const int which = data[0] % 3;
  const auto path = mcvio::fuzz::inputFile(data + 1, size - 1, kExtensions[which], "calibration");
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const mcvio::Config cfg = mcvio::importCalibration(path, kFormats[which]);
    try {
      cfg.validate();
    } catch (const mcvio::Error& e) {
      std::fprintf(stderr, "imported config refused: %s\n", e.what());
      mcvio::fuzz::finding("an imported calibration does not validate");
    }
  });
  return 0;
}
