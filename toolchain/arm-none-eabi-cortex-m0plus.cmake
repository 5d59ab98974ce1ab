# Cortex-M0+: ARMv6-M, no FPU, runs the fixed-point controller. -mcpu=cortex-m0plus restricts
# code generation to v6-M (Thumb-1 + the few Thumb-2 system instructions).
#   cmake --preset cortex-m0plus && cmake --build --preset cortex-m0plus
set(IMPTRACK_MCU_TARGET cortex-m0plus)
set(IMPTRACK_MCU_FLAGS "-mcpu=cortex-m0plus -mthumb -mfloat-abi=soft")
include("${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi-common.cmake")
