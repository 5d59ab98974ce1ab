# Install rules: the firmware core as a CMake package (imptrack::firmware, imptrack::hal; header
# only, no Eigen, usable from a cross build), the data files, the toolchain files and the host
# tools. `cmake --install build/host --prefix P` gives
#
#   P/include/imptrack/...                       firmware core and HAL seam headers
#   P/share/cmake/imptrack/                      imptrackConfig.cmake (+ version, targets,
#                                                ImptrackFirmwareRules.cmake, ImptrackWarnings.cmake)
#   P/share/imptrack/imptrack.dbc                the bus protocol
#   P/share/imptrack/toolchain/*.cmake           arm-none-eabi toolchain files
#   P/share/imptrack/specs/hydraulic.toml        imptrack-design's default spec
#   P/share/imptrack/plot_timing.py              imptrack-timing --plot
#   P/bin/imptrack-{design,timing,plant,fw-sil,fault-proxy}   (host builds)
#
# The tools find their data relative to their own executable (<exe dir>/IMPTRACK_DATA_REL), never
# through a compiled-in path, so an installed tree is relocatable and needs no source tree.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Off when imptrack is a subproject (add_subdirectory): the consumer installs its own image.
option(IMPTRACK_INSTALL "Generate the install rules (package, data, tools)" ${PROJECT_IS_TOP_LEVEL})

set(IMPTRACK_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/imptrack")
set(IMPTRACK_INSTALL_CMAKEDIR "${CMAKE_INSTALL_DATADIR}/cmake/imptrack")
# From the installed executables to the data directory (e.g. ../share/imptrack). The build tree
# mirrors it beside each tool (imptrack_tool_data), so the same lookup works there.
file(RELATIVE_PATH IMPTRACK_DATA_REL "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_DATADIR}/imptrack")

# imptrack_tool_data(<target> <source file> <path under share/imptrack>)
# Installs a data file the tool reads and links it into the build tree at the same place relative
# to the tool's executable (a symbolic link: edits in the source tree are seen without a rebuild).
function(imptrack_tool_data target source rel)
  get_filename_component(_dir "${rel}" DIRECTORY)
  set(_link "$<TARGET_FILE_DIR:${target}>/${IMPTRACK_DATA_REL}/${rel}")
  add_custom_command(TARGET ${target} POST_BUILD
    COMMAND "${CMAKE_COMMAND}" -E make_directory "$<TARGET_FILE_DIR:${target}>/${IMPTRACK_DATA_REL}/${_dir}"
    COMMAND "${CMAKE_COMMAND}" -E create_symlink "${source}" "${_link}"
    VERBATIM)
  if(IMPTRACK_INSTALL)
    install(FILES "${source}" DESTINATION "${IMPTRACK_INSTALL_DATADIR}/${_dir}")
  endif()
endfunction()

# imptrack_install_tool(<target>...): the host programs, into bin/.
function(imptrack_install_tool)
  if(IMPTRACK_INSTALL)
    install(TARGETS ${ARGN} RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
  endif()
endfunction()

# The package: called once from the top-level CMakeLists.txt after firmware/ and hal/.
function(imptrack_install_package)
  if(NOT IMPTRACK_INSTALL)
    return()
  endif()
  install(TARGETS imptrack_firmware imptrack_hal EXPORT imptrackTargets)
  install(DIRECTORY "${PROJECT_SOURCE_DIR}/firmware/include/" "${PROJECT_SOURCE_DIR}/hal/include/"
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
  install(EXPORT imptrackTargets NAMESPACE imptrack:: DESTINATION "${IMPTRACK_INSTALL_CMAKEDIR}")

  configure_package_config_file("${PROJECT_SOURCE_DIR}/tools/cmake/imptrackConfig.cmake.in"
    "${PROJECT_BINARY_DIR}/imptrackConfig.cmake"
    INSTALL_DESTINATION "${IMPTRACK_INSTALL_CMAKEDIR}"
    PATH_VARS IMPTRACK_INSTALL_DATADIR CMAKE_INSTALL_INCLUDEDIR)
  # Header only: the package fits a 32-bit MCU build made from a 64-bit host's install.
  write_basic_package_version_file("${PROJECT_BINARY_DIR}/imptrackConfigVersion.cmake"
    VERSION "${PROJECT_VERSION}" COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES "${PROJECT_BINARY_DIR}/imptrackConfig.cmake"
                "${PROJECT_BINARY_DIR}/imptrackConfigVersion.cmake"
                "${PROJECT_SOURCE_DIR}/tools/cmake/ImptrackFirmwareRules.cmake"
                "${PROJECT_SOURCE_DIR}/tools/cmake/ImptrackWarnings.cmake"
          DESTINATION "${IMPTRACK_INSTALL_CMAKEDIR}")

  install(FILES "${PROJECT_SOURCE_DIR}/firmware/protocol/imptrack.dbc" DESTINATION "${IMPTRACK_INSTALL_DATADIR}")
  install(FILES "${PROJECT_SOURCE_DIR}/toolchain/arm-none-eabi-common.cmake"
                "${PROJECT_SOURCE_DIR}/toolchain/arm-none-eabi-cortex-m4f.cmake"
                "${PROJECT_SOURCE_DIR}/toolchain/arm-none-eabi-cortex-m0plus.cmake"
          DESTINATION "${IMPTRACK_INSTALL_DATADIR}/toolchain")
endfunction()
