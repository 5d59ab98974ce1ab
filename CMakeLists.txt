cmake_minimum_required(VERSION 3.25)
project(imptrack VERSION 0.1.0 DESCRIPTION "Robust internal-model tracking controller and its SIL harness"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake")
include(ImptrackWarnings)  # imptrack::warnings: the warning policy every target links
include(ImptrackFirmwareRules)
include(ImptrackInstall)  # install rules, the imptrack CMake package (README "Installing")

option(IMPTRACK_BUILD_TESTS "Build the host test suite" ON)
option(IMPTRACK_BUILD_BENCH "Build the host benchmarks (bench/, tools/run-bench; never in cross builds)" ON)

# The firmware core and the HAL build for every target; host tools, the SIL and the tests only
# where there is a host (cross builds come from toolchain/ and the cortex-* presets).
add_subdirectory(firmware)
add_subdirectory(hal)
imptrack_install_package()

if(NOT CMAKE_CROSSCOMPILING)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  add_subdirectory(model)  # imptrack::model: plant models, exact ZOH (design tool, SIL, bench)
  add_subdirectory(sil)
  add_subdirectory(tools)
  if(IMPTRACK_BUILD_TESTS)
    enable_testing()
    include(ImptrackTesting)
    add_subdirectory(tests)
  endif()
  if(IMPTRACK_BUILD_BENCH)
    add_subdirectory(bench)
  endif()
endif()

# Last: every compiled target above links the warning policy (else the configure step fails).
imptrack_check_warnings()
