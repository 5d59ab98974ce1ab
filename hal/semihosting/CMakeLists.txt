# imptrack::hal_semihosting: Arm semihosting I/O (open/read/write/close/exit through a
# `bkpt 0xAB` trap on M-profile cores), the backend of the PIL images that firmware/targets links
# and QEMU services. Added by hal/CMakeLists.txt for Arm cross builds only: the trap needs a
# debugger or an emulator, so a board image never links it (firmware/targets/README.md).
add_library(imptrack_hal_semihosting STATIC semihosting.cpp)
add_library(imptrack::hal_semihosting ALIAS imptrack_hal_semihosting)
target_include_directories(imptrack_hal_semihosting PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
imptrack_firmware_rules(imptrack_hal_semihosting)
# -fstack-usage (.su next to the object) and -fcallgraph-info (.ci) feed the stack report of
# tools/mcu-report, as for the images that link this library.
target_compile_options(imptrack_hal_semihosting PRIVATE -fstack-usage -fcallgraph-info=su)
