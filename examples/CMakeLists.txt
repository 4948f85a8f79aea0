# Programs that show mcvio used as a library; built with the rest so that they keep compiling.
add_executable(odometry_live odometry_live.cpp)
target_link_libraries(odometry_live PRIVATE mcvio_pipeline spdlog::spdlog)
