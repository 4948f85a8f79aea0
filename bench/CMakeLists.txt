# Engine benchmark: dependency-free, so it also builds in MCVIO_FRONTEND_ONLY mode.
add_executable(frontend_engine_bench frontend_engine_bench.cpp)
target_link_libraries(frontend_engine_bench PRIVATE mcvio_frontend_core Threads::Threads)

# Micro-benchmarks of single steps (Google Benchmark; full build only: they reach the camera
# models and the back-end's factors). Skipped with a message where the library is missing.
if(NOT MCVIO_FRONTEND_ONLY)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(mcvio_micro_bench micro_bench.cpp)
    target_link_libraries(mcvio_micro_bench PRIVATE mcvio_estimator mcvio_frontend benchmark::benchmark)
    if(MCVIO_BUILD_TESTS)
      # A smoke run (each benchmark a few iterations): the programs keep building and running;
      # no figure is checked.
      add_test(NAME micro_bench_smoke COMMAND mcvio_micro_bench --benchmark_min_time=0.001)
      set_tests_properties(micro_bench_smoke PROPERTIES LABELS unit)
    endif()
  else()
    message(STATUS "mcvio: Google Benchmark not found, mcvio_micro_bench is not built")
  endif()
endif()
