# One GoogleTest binary per module. Tests that need ../shared/data find it through MCVIO_DATA
# or the default below, and skip with a message when it is absent.
function(mcvio_add_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS;PROPERTIES" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    MCVIO_DEFAULT_DATA_DIR="${MCVIO_DEFAULT_DATA_DIR}"
    MCVIO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    MCVIO_BINARY="$<TARGET_FILE:mcvio>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${T_LABEL} ${T_PROPERTIES})
endfunction()

mcvio_add_test(test_core SOURCES core/test_geometry.cpp core/test_time_queue.cpp LIBS mcvio_core)
mcvio_add_test(test_camera SOURCES camera/test_camera_models.cpp LIBS mcvio_camera)
mcvio_add_test(test_io SOURCES io/test_config.cpp io/test_calibration_import.cpp io/test_euroc_reader.cpp
  io/test_trajectory_io.cpp io/test_png_decode.cpp io/test_rosbag.cpp
  LIBS mcvio_io opencv_imgcodecs opencv_imgproc opencv_core PNG::PNG fmt::fmt)
mcvio_add_test(test_app SOURCES app/test_cli.cpp LIBS mcvio_core nlohmann_json::nlohmann_json)
add_dependencies(test_app mcvio)
mcvio_add_test(test_sim SOURCES sim/test_simulator.cpp LIBS mcvio_sim)
add_subdirectory(frontend)
mcvio_add_test(test_loop SOURCES loop/test_loop.cpp LIBS mcvio_loop mcvio_sim)
mcvio_add_test(test_eval SOURCES eval/test_trajectory_eval.cpp eval/test_cloud_eval.cpp LIBS mcvio_eval)
mcvio_add_test(test_imu SOURCES imu/test_preintegration.cpp imu/test_noise_meter.cpp LIBS mcvio_imu mcvio_sim)
mcvio_add_test(test_estimator SOURCES estimator/test_factors.cpp estimator/test_marginalization.cpp
  estimator/test_estimator.cpp estimator/test_initializer.cpp estimator/test_rig_scale.cpp estimator/test_ground_scale.cpp
  LIBS mcvio_estimator mcvio_sim mcvio_eval)
# End to end: the whole pipeline on a short rendered sequence (release build only; the
# sanitizer build runs the `unit` label). CTest runs each test in its own process, so the
# sequence is rendered once per ctest run by a fixture (9 s wall of the 2-core machine; each of
# the 14 tests rendered it again before) and removed after the last of them. The binary run
# by hand, without MCVIO_E2E_DATASET, renders its own.
set(MCVIO_E2E_DATASET ${CMAKE_CURRENT_BINARY_DIR}/e2e-data/euroc-like-13s)
add_test(NAME e2e_dataset_render
  COMMAND sh -c "rm -rf '${MCVIO_E2E_DATASET}' && '$<TARGET_FILE:mcvio>' simulate --scenario euroc-like --duration 13 --no-depth --out '${MCVIO_E2E_DATASET}'")
add_test(NAME e2e_dataset_remove COMMAND ${CMAKE_COMMAND} -E rm -rf ${MCVIO_E2E_DATASET})
set_tests_properties(e2e_dataset_render PROPERTIES FIXTURES_SETUP e2e_dataset LABELS e2e)
set_tests_properties(e2e_dataset_remove PROPERTIES FIXTURES_CLEANUP e2e_dataset LABELS e2e)
# The embedding example on the same sequence: 13 s at 20 Hz, initialised within 3 s, prints
# more than 200 poses, every line of stdout one (8 fields).
add_test(NAME example_odometry_live
  COMMAND sh -c "'$<TARGET_FILE:odometry_live>' '${MCVIO_E2E_DATASET}' > example_odometry_live.tum && n=$(awk 'NF == 8' example_odometry_live.tum | wc -l) && echo \"$n poses\" && test \"$n\" -gt 200 && test \"$n\" -eq $(wc -l < example_odometry_live.tum)")
set_tests_properties(example_odometry_live PROPERTIES FIXTURES_REQUIRED e2e_dataset LABELS e2e)
# The same example built by a project of its own against `cmake --install`'s package.
add_test(NAME install_consumer
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install/check.sh ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install-check
          ${MCVIO_E2E_DATASET} ${CMAKE_CXX_COMPILER})
set_tests_properties(install_consumer PROPERTIES FIXTURES_REQUIRED e2e_dataset LABELS e2e)
mcvio_add_test(test_pipeline SOURCES pipeline/test_pipeline.cpp LIBS mcvio_pipeline mcvio_report mcvio_sim nlohmann_json::nlohmann_json
  LABEL e2e PROPERTIES FIXTURES_REQUIRED e2e_dataset ENVIRONMENT MCVIO_E2E_DATASET=${MCVIO_E2E_DATASET})
