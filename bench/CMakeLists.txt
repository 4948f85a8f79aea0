# Engine benchmark: dependency-free, so it also builds in MCVIO_FRONTEND_ONLY mode.
add_executable(frontend_engine_bench frontend_engine_bench.cpp)
target_link_libraries(frontend_engine_bench PRIVATE mcvio_frontend_core Threads::Threads)
