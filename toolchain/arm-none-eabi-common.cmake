# Shared part of the arm-none-eabi toolchain files (Debian's gcc-arm-none-eabi with
# libnewlib-arm-none-eabi). Included by arm-none-eabi-cortex-*.cmake after they set
# IMPTRACK_MCU_TARGET and IMPTRACK_MCU_FLAGS.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

# Binutils and compilers: found on PATH (Debian installs them in /usr/bin) or under
# ARM_NONE_EABI_ROOT/bin when that is set (e.g. an Arm GNU Toolchain tarball).
set(_imptrack_hints "")
if(DEFINED ENV{ARM_NONE_EABI_ROOT})
  list(APPEND _imptrack_hints "$ENV{ARM_NONE_EABI_ROOT}/bin")
endif()
foreach(_tool gcc g++ ar ranlib objcopy objdump size nm readelf strip)
  string(TOUPPER "${_tool}" _var)
  string(REPLACE "+" "X" _var "${_var}")
  find_program(IMPTRACK_ARM_${_var} arm-none-eabi-${_tool} HINTS ${_imptrack_hints} REQUIRED)
endforeach()
set(CMAKE_C_COMPILER "${IMPTRACK_ARM_GCC}")
set(CMAKE_CXX_COMPILER "${IMPTRACK_ARM_GXX}")
set(CMAKE_ASM_COMPILER "${IMPTRACK_ARM_GCC}")
set(CMAKE_AR "${IMPTRACK_ARM_AR}" CACHE FILEPATH "" FORCE)
set(CMAKE_RANLIB "${IMPTRACK_ARM_RANLIB}" CACHE FILEPATH "" FORCE)
set(CMAKE_OBJCOPY "${IMPTRACK_ARM_OBJCOPY}" CACHE FILEPATH "" FORCE)
set(CMAKE_OBJDUMP "${IMPTRACK_ARM_OBJDUMP}" CACHE FILEPATH "" FORCE)
set(CMAKE_SIZE "${IMPTRACK_ARM_SIZE}" CACHE FILEPATH "")
set(CMAKE_NM "${IMPTRACK_ARM_NM}" CACHE FILEPATH "" FORCE)
set(CMAKE_READELF "${IMPTRACK_ARM_READELF}" CACHE FILEPATH "" FORCE)
set(CMAKE_STRIP "${IMPTRACK_ARM_STRIP}" CACHE FILEPATH "" FORCE)

# No OS to link a test program against: compiler checks build a static library only.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

set(IMPTRACK_MCU_TARGET "${IMPTRACK_MCU_TARGET}" CACHE STRING "MCU target of this cross build" FORCE)

# Code generation for every translation unit; the firmware warning set comes from
# imptrack_firmware_rules(). -ffp-contract=off keeps float operation order identical to the host.
set(_imptrack_common "${IMPTRACK_MCU_FLAGS} -ffunction-sections -fdata-sections -ffp-contract=off")
set(CMAKE_C_FLAGS_INIT "${_imptrack_common}")
set(CMAKE_CXX_FLAGS_INIT
    "${_imptrack_common} -fno-exceptions -fno-rtti -fno-unwind-tables -fno-asynchronous-unwind-tables -fno-threadsafe-statics -fno-use-cxa-atexit")
set(CMAKE_ASM_FLAGS_INIT "${IMPTRACK_MCU_FLAGS}")
# newlib-nano for the few libc routines the compiler may call (memcpy, memset); start-up code is
# our own (firmware/targets/common/startup.cpp), so no crt0.
set(CMAKE_EXE_LINKER_FLAGS_INIT
    "${IMPTRACK_MCU_FLAGS} -Wl,--gc-sections -nostartfiles --specs=nano.specs -Wl,--no-warn-rwx-segments")

# Optimisation per build type (CMake's defaults would add -O3 to Release): the presets use
# Release = -O2, the configuration of the figures in tools/mcu-report.
foreach(_lang C CXX)
  set(CMAKE_${_lang}_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "")
  set(CMAKE_${_lang}_FLAGS_MINSIZEREL "-Os -DNDEBUG" CACHE STRING "")
  set(CMAKE_${_lang}_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG" CACHE STRING "")
  set(CMAKE_${_lang}_FLAGS_DEBUG "-Og -g" CACHE STRING "")
endforeach()
