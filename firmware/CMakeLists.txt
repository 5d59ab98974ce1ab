# imptrack::firmware: the controller core (header-only, freestanding: no heap, no exceptions,
# no RTTI, no Eigen, no OS or bus types).
add_library(imptrack_firmware INTERFACE)
add_library(imptrack::firmware ALIAS imptrack_firmware)
target_include_directories(imptrack_firmware INTERFACE
  "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>" "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
set_target_properties(imptrack_firmware PROPERTIES EXPORT_NAME firmware)
target_compile_features(imptrack_firmware INTERFACE cxx_std_20)

# Compiles every controller instantiation under the firmware rules, so a violation of
# -fno-exceptions, -fno-rtti or the warning set fails the build on every target.
add_library(imptrack_firmware_check STATIC src/firmware_check.cpp)
add_library(imptrack::firmware_check ALIAS imptrack_firmware_check)
# (imptrack::hal: the seam headers the run-time app/node.hpp is generic over)
target_link_libraries(imptrack_firmware_check PRIVATE imptrack::firmware imptrack::hal)
imptrack_firmware_rules(imptrack_firmware_check)

# MCU images, start-up code and link rules (cross builds of this project only; see toolchain/). An
# MCU project that adds imptrack with add_subdirectory brings its own start-up and linker script.
if(CMAKE_CROSSCOMPILING AND PROJECT_IS_TOP_LEVEL)
  add_subdirectory(targets)
endif()
