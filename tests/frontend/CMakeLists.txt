# Front-end core tests use a minimal harness (mini_test.hpp), not GoogleTest: they must
# also build and run in MCVIO_FRONTEND_ONLY builds on machines with only a compiler and nvcc.
add_executable(test_frontend_core test_frontend_core.cpp)
target_link_libraries(test_frontend_core PRIVATE mcvio_frontend_core)
target_include_directories(test_frontend_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME frontend_core COMMAND test_frontend_core)
set_tests_properties(frontend_core PROPERTIES LABELS unit)

if(NOT MCVIO_FRONTEND_ONLY)
  mcvio_add_test(test_frontend SOURCES test_tracker.cpp LIBS mcvio_frontend mcvio_sim)
endif()

# GPU tests (skip with a message where no device is usable).
if(MCVIO_HAVE_CUDA)
  add_executable(test_cuda_engine test_cuda_engine.cpp)
  target_link_libraries(test_cuda_engine PRIVATE mcvio_frontend_core)
  target_include_directories(test_cuda_engine PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME cuda_engine COMMAND test_cuda_engine)
  set_tests_properties(cuda_engine PROPERTIES LABELS "unit;gpu")
endif()
