# `cmake --install build [--prefix DIR]`: the `mcvio` command, the libraries, the headers and a
# CMake package, so that another project can write
#   find_package(mcvio REQUIRED)
#   target_link_libraries(my_node PRIVATE mcvio::pipeline)
# (examples/odometry_live.cpp; tests/install/ builds it against an installed copy).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(MCVIO_INSTALLED_LIBS mcvio_core mcvio_camera mcvio_io mcvio_sim mcvio_imu mcvio_frontend_core mcvio_frontend
    mcvio_estimator mcvio_loop mcvio_eval mcvio_report mcvio_pipeline)
if(TARGET mcvio_frontend_cuda)
  list(APPEND MCVIO_INSTALLED_LIBS mcvio_frontend_cuda)
endif()
foreach(lib IN LISTS MCVIO_INSTALLED_LIBS)
  string(REPLACE "mcvio_" "" short ${lib})
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${short})
endforeach()

install(TARGETS ${MCVIO_INSTALLED_LIBS} EXPORT mcvioTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS mcvio RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/mcvio DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/share/scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/mcvio)
install(EXPORT mcvioTargets NAMESPACE mcvio:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mcvio)

set(MCVIO_CONFIG_WITH_CUDA ${MCVIO_HAVE_CUDA})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/mcvioConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/mcvioConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mcvio)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mcvioConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mcvioConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/mcvioConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mcvio)
