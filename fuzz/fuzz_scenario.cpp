// Scenario files (`mcvio simulate --scenario my_rig.yaml`): parseScenario on any text, then
// what simulate() builds from an accepted scenario before it renders — its rig's config, the
// trajectory spline, the IMU synthesized along it, the scene and its map — over at most a
// second of the scenario's time, so that each input costs milliseconds. Rendering is left
// out: its cost grows with the resolution and the rate a scenario asks for, as it should.
#include <algorithm>

#include "fuzz_support.hpp"
#include "mcvio/sim/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  static const auto base = mcvio::fuzz::scratchDir("scenario");
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const mcvio::sim::Scenario sc = mcvio::sim::parseScenario(text, "fuzz.yaml", base);
    try {
      mcvio::sim::scenarioConfig(sc).validate();
    } catch (const mcvio::Error& e) {
      std::fprintf(stderr, "rig config refused: %s\n", e.what());
      mcvio::fuzz::finding("an accepted scenario describes a rig mcvio refuses");
    }
    if (sc.imu_source != "synthetic" || sc.trajectory.type == "replay") return;  // needs data files
    const double span = std::min(sc.duration_s, 1.0);
    const mcvio::Timestamp t0 = 1'000'000'000LL;
    const auto traj = mcvio::sim::makeTrajectory(sc.trajectory, t0, span + 1.0);
    auto io = sc.imu_synth;
    const auto imu = mcvio::sim::synthesizeImu(traj, t0, t0 + mcvio::fromSeconds(span), sc.imu, io);
    for (const auto& s : imu.samples)
      if (!s.gyro.allFinite() || !s.accel.allFinite()) mcvio::fuzz::finding("synthesized IMU sample is not finite");
    // Textures at 64 px at most: a built-in scenario's 1024 px textures take seconds under
    // the sanitizers, and their size is the parser's to check, their content the simulator's tests'.
    auto spec = sc.scene;
    spec.texture_size = std::min(spec.texture_size, 64);
    const auto scene = mcvio::sim::buildScene(spec, &traj);
    (void)scene.samplePoints(sc.map_density, sc.seed);
  });
  return 0;
}
