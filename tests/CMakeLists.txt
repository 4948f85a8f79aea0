# One GoogleTest binary per module. Tests that need ../shared/data find it through MCVIO_DATA
# or the default below, and skip with a message when it is absent.
function(mcvio_add_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${T_SOURCES} ${PROJECT_SOURCE_DIR}/tests/test_main.cpp)
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    MCVIO_DEFAULT_DATA_DIR="${MCVIO_DEFAULT_DATA_DIR}"
    MCVIO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    MCVIO_BINARY="$<TARGET_FILE:mcvio>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${T_LABEL})
endfunction()

mcvio_add_test(test_core SOURCES core/test_geometry.cpp core/test_time_queue.cpp LIBS mcvio_core)
mcvio_add_test(test_camera SOURCES camera/test_camera_models.cpp LIBS mcvio_camera)
mcvio_add_test(test_io SOURCES io/test_config.cpp io/test_calibration_import.cpp io/test_euroc_reader.cpp
  io/test_trajectory_io.cpp io/test_png_decode.cpp LIBS mcvio_io opencv_imgcodecs opencv_core PNG::PNG)
mcvio_add_test(test_app SOURCES app/test_cli.cpp LIBS mcvio_core nlohmann_json::nlohmann_json)
add_dependencies(test_app mcvio)
mcvio_add_test(test_sim SOURCES sim/test_simulator.cpp LIBS mcvio_sim)
add_subdirectory(frontend)
mcvio_add_test(test_eval SOURCES eval/test_trajectory_eval.cpp eval/test_cloud_eval.cpp LIBS mcvio_eval)
mcvio_add_test(test_imu SOURCES imu/test_preintegration.cpp LIBS mcvio_imu mcvio_sim)
mcvio_add_test(test_estimator SOURCES estimator/test_factors.cpp estimator/test_marginalization.cpp
  estimator/test_estimator.cpp estimator/test_initializer.cpp estimator/test_rig_scale.cpp estimator/test_ground_scale.cpp
  LIBS mcvio_estimator mcvio_sim mcvio_eval)
# End to end: renders a short sequence and runs the whole pipeline (release build only; the
# sanitizer build runs the `unit` label).
mcvio_add_test(test_pipeline SOURCES pipeline/test_pipeline.cpp LIBS mcvio_pipeline mcvio_report mcvio_sim nlohmann_json::nlohmann_json
  LABEL e2e)
