# The run loop as a library (flipsim/run.h): scenes read by name, and flipsim::run with its
# outputs, background writer, checkpoints, resume, guards and stop handling. The CLI, the
# Python module and other programs drive flipsim through it. Deps: the core, src/io,
# src/surface, src/whitewater, src/render.
add_library(flipsim_runner
  api.cpp
  run.cpp
  output_queue.cpp
  progress.cpp
  run_folder.cpp
  sweep.cpp
)
# flipsim/run.h and flipsim/flipsim.h (public), runner/*.h (the CLI's too).
target_include_directories(flipsim_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_runner PUBLIC flipsim PRIVATE nlohmann_json::nlohmann_json flipsim_io flipsim_surface flipsim_whitewater flipsim_render flipsim_warnings)
set_source_files_properties(api.cpp PROPERTIES COMPILE_DEFINITIONS FLIPSIM_VERSION="${PROJECT_VERSION}")

# The installed library (`cmake --install build --prefix P`): one shared object holding the core,
# io, surface, render and runner, so that a program links flipsim::flipsim alone and OpenVDB,
# Embree and the others stay private to it. Only the public headers are installed: the core's
# (flipsim/...) and flipsim/run.h, flipsim/flipsim.h; they need oneTBB's.
add_library(flipsim_shared SHARED library.cpp)
# The archives whole (every symbol, not only those library.cpp uses), then as plain link items
# for what they link in turn (OpenVDB, Embree, ...). ($<LINK_LIBRARY:WHOLE_ARCHIVE> refuses an
# archive that also comes in as another's dependency.)
set(FLIPSIM_ARCHIVES flipsim_runner flipsim_render flipsim_whitewater flipsim_surface flipsim_io flipsim)
set(FLIPSIM_WHOLE -Wl,--whole-archive)
foreach(a ${FLIPSIM_ARCHIVES})
  list(APPEND FLIPSIM_WHOLE $<TARGET_FILE:${a}>)
endforeach()
list(APPEND FLIPSIM_WHOLE -Wl,--no-whole-archive)
target_link_libraries(flipsim_shared PRIVATE ${FLIPSIM_WHOLE} ${FLIPSIM_ARCHIVES} flipsim_warnings PUBLIC TBB::tbb)
target_include_directories(flipsim_shared PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}> $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
  $<INSTALL_INTERFACE:include>)
set_target_properties(flipsim_shared PROPERTIES OUTPUT_NAME flipsim EXPORT_NAME flipsim
                      VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
add_library(flipsim::flipsim ALIAS flipsim_shared)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS flipsim_shared EXPORT flipsimTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/src/flipsim/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/flipsim FILES_MATCHING PATTERN "*.h")
install(FILES flipsim/flipsim.h flipsim/run.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/flipsim)
install(EXPORT flipsimTargets NAMESPACE flipsim:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flipsim)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/flipsimConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/flipsimConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flipsim)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/flipsimConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/flipsimConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/flipsimConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flipsim)
