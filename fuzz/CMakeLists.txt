# Fuzz targets for every reader of outside input (docs/architecture.md, "Fuzzing the readers"). With
# MCVIO_BUILD_FUZZERS=ON (clang) each is a libFuzzer binary that searches for inputs; in every
# other build each links replay_main.cpp and a ctest runs it once over its corpus (the seeds
# and every input a search has turned up), under the sanitizers in the sanitizer build.
set(MCVIO_FUZZ_TARGETS image config calibration tables dataset scenario tracker rosbag)
# What each target reads with (mcvio_io unless named here).
set(MCVIO_FUZZ_LIBS_scenario mcvio_sim)
set(MCVIO_FUZZ_LIBS_tracker mcvio_frontend mcvio_frontend_cuda_emulated)
# Seeds that live elsewhere in the tree: the built-in scenarios.
set(MCVIO_FUZZ_MORE_SEEDS_scenario ${PROJECT_SOURCE_DIR}/share/scenarios)
# And the bags ROS's own library wrote for the reader's tests.
set(MCVIO_FUZZ_MORE_SEEDS_rosbag ${PROJECT_SOURCE_DIR}/tests/data/rosbag)
foreach(t IN LISTS MCVIO_FUZZ_TARGETS)
  if(MCVIO_BUILD_FUZZERS)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(fuzz_${t} fuzz_${t}.cpp replay_main.cpp)
    add_test(NAME fuzz_replay_${t} COMMAND fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t} ${MCVIO_FUZZ_MORE_SEEDS_${t}})
    set_tests_properties(fuzz_replay_${t} PROPERTIES LABELS unit)
  endif()
  if(NOT MCVIO_FUZZ_LIBS_${t})
    set(MCVIO_FUZZ_LIBS_${t} mcvio_io)
  endif()
  target_link_libraries(fuzz_${t} PRIVATE ${MCVIO_FUZZ_LIBS_${t}})
endforeach()
