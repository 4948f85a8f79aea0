# One library per module; the `mcvio` command links them all.
add_subdirectory(frontend)
add_library(mcvio_core
  core/error.cpp
  core/geometry.cpp
  core/sensor.cpp
  core/thread_pool.cpp)
target_include_directories(mcvio_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(mcvio_core PUBLIC Eigen3::Eigen Threads::Threads)

add_library(mcvio_camera camera/camera_model.cpp)
# Ceres only for its header-only Jet type (automatic differentiation of projections).
target_link_libraries(mcvio_camera PUBLIC mcvio_core Ceres::ceres)

add_library(mcvio_io
  io/csv.cpp
  io/yaml_node.cpp
  io/config.cpp
  io/calibration_import.cpp
  io/euroc_reader.cpp
  io/trajectory_io.cpp
  io/point_cloud_io.cpp
  io/image_io.cpp
  io/png_gray8.cpp
  io/rosbag.cpp)
target_link_libraries(mcvio_io
  PUBLIC mcvio_camera yaml-cpp
  PRIVATE opencv_imgcodecs opencv_core PNG::PNG PkgConfig::libdeflate BZip2::BZip2 PkgConfig::liblz4 nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt)

# The built-in scenarios are compiled into the binary so `--scenario NAME` works anywhere.
file(GLOB MCVIO_SCENARIO_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/share/scenarios/*.yaml)
set(MCVIO_SCENARIOS_INC ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_scenarios.inc)
add_custom_command(OUTPUT ${MCVIO_SCENARIOS_INC}
  COMMAND ${CMAKE_COMMAND} -DDIR=${PROJECT_SOURCE_DIR}/share/scenarios -DOUT=${MCVIO_SCENARIOS_INC}
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedScenarios.cmake
  DEPENDS ${MCVIO_SCENARIO_FILES} ${PROJECT_SOURCE_DIR}/cmake/EmbedScenarios.cmake
  COMMENT "Embedding built-in scenarios")
add_library(mcvio_sim
  sim/spline.cpp
  sim/trajectory.cpp
  sim/imu_synth.cpp
  sim/texture.cpp
  sim/scene.cpp
  sim/renderer.cpp
  sim/scenario.cpp
  sim/simulate.cpp
  ${MCVIO_SCENARIOS_INC})
target_include_directories(mcvio_sim PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(mcvio_sim PRIVATE MCVIO_DEFAULT_DATA_DIR="${MCVIO_DEFAULT_DATA_DIR}")
target_link_libraries(mcvio_sim PUBLIC mcvio_io)

add_library(mcvio_imu imu/preintegration.cpp imu/imu_interval.cpp imu/noise_meter.cpp)
target_link_libraries(mcvio_imu PUBLIC mcvio_io)

add_library(mcvio_estimator
  estimator/factors.cpp
  estimator/marginalization.cpp
  estimator/feature_manager.cpp
  estimator/estimator.cpp
  estimator/initialization/five_point.cpp
  estimator/initialization/ground_scale.cpp
  estimator/initialization/initializer.cpp
  estimator/initialization/rig_scale.cpp)
target_link_libraries(mcvio_estimator PUBLIC mcvio_imu mcvio_frontend Ceres::ceres PRIVATE spdlog::spdlog fmt::fmt)

# Loop closure: place recognition on the keyframes, a 4-DoF pose graph (loop/loop_closer.hpp).
add_library(mcvio_loop loop/heading.cpp loop/descriptor.cpp loop/absolute_pose.cpp loop/pose_graph.cpp loop/loop_closer.cpp)
target_link_libraries(mcvio_loop PUBLIC mcvio_core Ceres::ceres)

add_library(mcvio_eval eval/trajectory_eval.cpp eval/cloud_eval.cpp)
target_link_libraries(mcvio_eval PUBLIC mcvio_io PRIVATE fmt::fmt)

add_library(mcvio_report report/svg_plot.cpp report/report.cpp)
target_link_libraries(mcvio_report PUBLIC mcvio_eval PRIVATE fmt::fmt nlohmann_json::nlohmann_json)

add_library(mcvio_pipeline pipeline/pipeline.cpp pipeline/run_loop.cpp pipeline/odometry.cpp pipeline/init_rate.cpp pipeline/backend_bench.cpp)
target_link_libraries(mcvio_pipeline PUBLIC mcvio_estimator mcvio_frontend mcvio_eval mcvio_loop
  PRIVATE spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json)

add_executable(mcvio
  app/main.cpp
  app/log.cpp
  app/progress.cpp
  app/cmd_info.cpp
  app/cmd_config.cpp
  app/cmd_simulate.cpp
  app/cmd_bench.cpp
  app/cmd_eval.cpp
  app/cmd_run.cpp
  app/cmd_report.cpp
  app/cmd_init_rate.cpp)
target_compile_definitions(mcvio PRIVATE MCVIO_VERSION="${PROJECT_VERSION}")
# Every subcommand registers its options with CLI11, which is header-only here (Debian 12's
# 2.1.2): compiled once per file it cost 4.4 s (-O3) / 8.7 s (the sanitizer build's -O1) of
# each. Batched four files to a translation unit, the app's build is a third of that.
set_target_properties(mcvio PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 4)
target_link_libraries(mcvio PRIVATE mcvio_pipeline mcvio_report mcvio_eval mcvio_frontend mcvio_sim mcvio_io CLI11::CLI11 spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json)
