# Cortex-M4F: hard float (FPv4-SP, single precision), runs the float controller.
#   cmake --preset cortex-m4f && cmake --build --preset cortex-m4f
set(IMPTRACK_MCU_TARGET cortex-m4f)
set(IMPTRACK_MCU_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
include("${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake")
