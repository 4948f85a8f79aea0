# The front-end core: a C++ compiler and the standard library only (no Eigen, OpenCV, ...),
# so that it and its CUDA backend build on GPU machines without Debian libraries.
add_library(mcvio_frontend_core
  image_pyramid.cpp
  harris.cpp
  quadtree.cpp
  lk.cpp
  anchor_refine.cpp
  cpu_engine.cpp
  vector_width.cpp)
target_include_directories(mcvio_frontend_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_compile_features(mcvio_frontend_core PUBLIC cxx_std_17)
# simd.hpp's 8- and 16-float vector types pass between inline functions inside this library only, never
# across its interface, so GCC's note that their ABI depends on AVX does not concern us.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(mcvio_frontend_core PRIVATE -Wno-psabi)
endif()

# The CUDA engine when a CUDA compiler was found; otherwise a stub that says why not.
if(MCVIO_HAVE_CUDA)
  find_package(CUDAToolkit REQUIRED)
  add_library(mcvio_frontend_cuda cuda/cuda_engine.cu)
  target_include_directories(mcvio_frontend_cuda PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
  target_link_libraries(mcvio_frontend_cuda PRIVATE CUDA::cudart_static)
  set_target_properties(mcvio_frontend_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON)
  target_compile_options(mcvio_frontend_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -lineinfo>)
  target_link_libraries(mcvio_frontend_core PUBLIC mcvio_frontend_cuda)
else()
  target_sources(mcvio_frontend_core PRIVATE cuda_unavailable.cpp)
endif()

# The CUDA engine's own source compiled as C++ against a CPU emulator of the CUDA runtime
# (cuda/emulation/emulator.hpp), for the tests: the kernels and the engine's host code then
# run in every build, with or without nvcc and a GPU, under the sanitizers too (and under
# the tracker's fuzz target).
if(MCVIO_BUILD_TESTS OR MCVIO_BUILD_FUZZERS)
  add_library(mcvio_frontend_cuda_emulated STATIC cuda/emulation/emulator.cpp cuda/emulation/cuda_engine_emulated.cpp)
  target_include_directories(mcvio_frontend_cuda_emulated PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cuda/emulation)
  target_link_libraries(mcvio_frontend_cuda_emulated PUBLIC mcvio_frontend_core)
endif()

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
  track_quality.cpp
  groundtruth_tracker.cpp)
target_link_libraries(mcvio_frontend
  PUBLIC mcvio_frontend_core mcvio_io
  PRIVATE opencv_core opencv_imgproc opencv_video opencv_calib3d spdlog::spdlog)
