cmake_minimum_required(VERSION 3.22)
project(mcvio VERSION 0.1.0 DESCRIPTION "Multi-camera visual-inertial odometry" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# ---- options -----------------------------------------------------------------
option(MCVIO_FRONTEND_ONLY "Build only the dependency-free front-end core (C++ compiler + optional CUDA)" OFF)
set(MCVIO_WITH_CUDA "AUTO" CACHE STRING "CUDA front-end backend: AUTO, ON or OFF")
set_property(CACHE MCVIO_WITH_CUDA PROPERTY STRINGS AUTO ON OFF)
set(MCVIO_WITH_ROS "AUTO" CACHE STRING "ROS 1 adapters: AUTO, ON or OFF")
set_property(CACHE MCVIO_WITH_ROS PROPERTY STRINGS AUTO ON OFF)
option(MCVIO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MCVIO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MCVIO_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(MCVIO_NATIVE "Optimise for the build machine's CPU (-march=native)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(McvioWarnings)
include(McvioCuda)

if(MCVIO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MCVIO_NATIVE)
  add_compile_options(-march=native)
endif()

if(MCVIO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Where tests look for ../shared/data when MCVIO_DATA is not set.
set(MCVIO_DEFAULT_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data")

if(MCVIO_FRONTEND_ONLY)
  message(STATUS "mcvio: MCVIO_FRONTEND_ONLY=ON, building the dependency-free front-end core only")
  return()
endif()

# ---- full build: Debian 12 dependencies ---------------------------------------
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs video calib3d)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
include(McvioRos)

add_subdirectory(src)
if(MCVIO_BUILD_TESTS)
  add_subdirectory(tests)
endif()
