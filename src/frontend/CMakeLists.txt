# The front-end core: a C++ compiler and the standard library only (no Eigen, OpenCV, ...),
# so that it and its CUDA backend build on GPU machines without Debian libraries.
add_library(mcvio_frontend_core
  image_pyramid.cpp
  harris.cpp
  quadtree.cpp
  lk.cpp)
target_include_directories(mcvio_frontend_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_features(mcvio_frontend_core PUBLIC cxx_std_17)
