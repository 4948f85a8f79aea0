# The front-end core: a C++ compiler and the standard library only (no Eigen, OpenCV, ...),
# so that it and its CUDA backend build on GPU machines without Debian libraries.
add_library(mcvio_frontend_core
  image_pyramid.cpp
  harris.cpp
  quadtree.cpp
  lk.cpp)
target_include_directories(mcvio_frontend_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(mcvio_frontend_core PUBLIC cxx_std_17)

if(MCVIO_FRONTEND_ONLY)
  return()
endif()

# The trackers on top of the core: camera models (bearings), RANSAC (Eigen), the OpenCV
# baseline, and the multi-camera front-end.
add_library(mcvio_frontend
  tracker_common.cpp
  cpu_tracker.cpp
  opencv_tracker.cpp
  ransac.cpp
  frontend.cpp
  track_quality.cpp)
target_link_libraries(mcvio_frontend
  PUBLIC mcvio_frontend_core mcvio_io
  PRIVATE opencv_core opencv_imgproc opencv_video opencv_calib3d spdlog::spdlog)
