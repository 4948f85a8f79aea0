# Front-end core tests use a minimal harness (mini_test.hpp), not GoogleTest: they must
# also build and run in MCVIO_FRONTEND_ONLY builds on machines with only a compiler and nvcc.
add_executable(test_frontend_core test_frontend_core.cpp)
target_link_libraries(test_frontend_core PRIVATE mcvio_frontend_core)
target_include_directories(test_frontend_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME frontend_core COMMAND test_frontend_core)
set_tests_properties(frontend_core PROPERTIES LABELS unit)

if(NOT MCVIO_FRONTEND_ONLY)
  mcvio_add_test(test_frontend SOURCES test_tracker.cpp LIBS mcvio_frontend mcvio_sim mcvio_frontend_cuda_emulated)
endif()

# The CPU emulator of CUDA, and the same GPU tests against the CUDA engine it runs: always
# built and run, the engine's tests once in each order of a warp's lanes.
add_executable(test_cuda_emulator test_cuda_emulator.cpp)
target_link_libraries(test_cuda_emulator PRIVATE mcvio_frontend_cuda_emulated)
target_include_directories(test_cuda_emulator PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME cuda_emulator COMMAND test_cuda_emulator)
add_executable(test_cuda_engine_emulated test_cuda_engine.cpp)
target_compile_definitions(test_cuda_engine_emulated PRIVATE MCVIO_CUDA_EMULATED)
target_link_libraries(test_cuda_engine_emulated PRIVATE mcvio_frontend_cuda_emulated)
target_include_directories(test_cuda_engine_emulated PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME cuda_engine_emulated COMMAND test_cuda_engine_emulated)
add_test(NAME cuda_engine_emulated_reverse_lanes COMMAND test_cuda_engine_emulated)
set_tests_properties(cuda_engine_emulated_reverse_lanes PROPERTIES ENVIRONMENT MCVIO_CUDA_EMULATOR_LANES=reverse)
# And once with the device's context made before the first engine (the runtime then refuses
# the engine's request for blocking waits).
add_test(NAME cuda_engine_emulated_active_device COMMAND test_cuda_engine_emulated)
set_tests_properties(cuda_engine_emulated_active_device PROPERTIES ENVIRONMENT MCVIO_CUDA_EMULATOR_ACTIVE=1)
set_tests_properties(cuda_emulator cuda_engine_emulated cuda_engine_emulated_reverse_lanes cuda_engine_emulated_active_device
  PROPERTIES LABELS unit)

# GPU tests (skip with a message where no device is usable).
if(MCVIO_HAVE_CUDA)
  add_executable(test_cuda_engine test_cuda_engine.cpp)
  target_link_libraries(test_cuda_engine PRIVATE mcvio_frontend_core)
  target_include_directories(test_cuda_engine PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME cuda_engine COMMAND test_cuda_engine)
  set_tests_properties(cuda_engine PROPERTIES LABELS "unit;gpu")
endif()
