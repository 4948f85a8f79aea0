# A project of its own that uses an installed mcvio (`cmake --install`), as a robot's
# software would: find_package(mcvio), link mcvio::pipeline, build the embedding example.
# tests/CMakeLists.txt's `install_consumer` test installs the build into a scratch prefix and
# builds and runs this against it.
cmake_minimum_required(VERSION 3.22)
project(mcvio_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(mcvio 0.1 REQUIRED)
add_executable(odometry_live ${CMAKE_CURRENT_SOURCE_DIR}/../../examples/odometry_live.cpp)
target_link_libraries(odometry_live PRIVATE mcvio::pipeline spdlog::spdlog)
