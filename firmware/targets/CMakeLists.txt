# MCU images (cross builds only: presets cortex-m4f and cortex-m0plus, toolchain/).
#
#   imptrack_pil_<target>.elf   the PIL image: controller + semihosting backend, run in QEMU
#   imptrack_board_<target>.elf the board-port skeleton (built, not run)
#   probe_<rule>                link probes (EXCLUDE_FROM_ALL): each uses a forbidden facility
#                               and must fail to link; tests/pil builds them and checks that.
if(NOT IMPTRACK_MCU_TARGET)
  message(FATAL_ERROR "firmware/targets: use a toolchain file from toolchain/ (IMPTRACK_MCU_TARGET unset)")
endif()

set(_targets_dir "${CMAKE_CURRENT_SOURCE_DIR}")
set(_linker_script "${_targets_dir}/${IMPTRACK_MCU_TARGET}.ld")
if(NOT EXISTS "${_linker_script}")
  message(FATAL_ERROR "firmware/targets: no linker script for ${IMPTRACK_MCU_TARGET}")
endif()

# The link rules: definitions of malloc/new/printf/__cxa_throw/... that fail to link when used.
add_library(imptrack_mcu_link_rules OBJECT common/forbidden_symbols.cpp)
target_link_libraries(imptrack_mcu_link_rules PRIVATE imptrack::warnings)
target_compile_options(imptrack_mcu_link_rules PRIVATE -Wno-builtin-declaration-mismatch -Wno-missing-attributes)

# Start-up code (vector table, .data/.bss, FPU enable).
add_library(imptrack_mcu_startup OBJECT common/startup.cpp)
imptrack_firmware_rules(imptrack_mcu_startup)

# The target HAL backend, semihosting I/O (the PIL backend), is hal/semihosting (built by hal/).

add_library(imptrack_targets_common INTERFACE)
target_include_directories(imptrack_targets_common INTERFACE "${_targets_dir}/common/include")
# imptrack::hal: the CAN / clock seam the run-time (app/node.hpp) and the ports are written against.
target_link_libraries(imptrack_targets_common INTERFACE imptrack::firmware imptrack::hal)

# Links an MCU executable with the start-up code, the link rules and the linker script.
function(imptrack_mcu_executable name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE imptrack::warnings)
  target_sources(${name} PRIVATE $<TARGET_OBJECTS:imptrack_mcu_startup>
                                 $<TARGET_OBJECTS:imptrack_mcu_link_rules>)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf" LINK_DEPENDS
                        "${_linker_script};${_targets_dir}/common/sections.ld")
  target_link_options(${name} PRIVATE "-T${_linker_script}" "-L${_targets_dir}/common"
                      "-Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map" -Wl,--print-memory-usage)
endfunction()

set(_pil "imptrack_pil_${IMPTRACK_MCU_TARGET}")
imptrack_mcu_executable(${_pil} pil/pil_main.cpp)
target_link_libraries(${_pil} PRIVATE imptrack_targets_common imptrack_hal_semihosting)
target_compile_definitions(${_pil} PRIVATE IMPTRACK_TARGET_NAME="${IMPTRACK_MCU_TARGET}")
if(IMPTRACK_MCU_TARGET STREQUAL "cortex-m0plus")
  target_compile_definitions(${_pil} PRIVATE IMPTRACK_PIL_FIXED=1)
endif()
# -fstack-usage (.su next to the object) and -fcallgraph-info (.ci: the call graph with each
# function's frame) feed the stack report of tools/mcu-report.
target_compile_options(${_pil} PRIVATE -fstack-usage -fcallgraph-info=su)
target_compile_options(imptrack_mcu_startup PRIVATE -fstack-usage -fcallgraph-info=su)
imptrack_firmware_rules(${_pil})
add_custom_command(TARGET ${_pil} POST_BUILD
  COMMAND "${CMAKE_SIZE}" -A "$<TARGET_FILE:${_pil}>" > "$<TARGET_FILE_DIR:${_pil}>/${_pil}.size.txt"
  COMMAND "${CMAKE_NM}" -S --size-sort "$<TARGET_FILE:${_pil}>" > "$<TARGET_FILE_DIR:${_pil}>/${_pil}.nm.txt"
  VERBATIM)

# The Cortex-M0+ also gets the short-coefficient image (imptrack/arith_short.hpp): the same
# values and parameters with 16-bit coefficient mantissas; the exact-policy image above stays the
# reference. tests/pil runs and counts both.
if(IMPTRACK_MCU_TARGET STREQUAL "cortex-m0plus")
  set(_pil_short "imptrack_pil_${IMPTRACK_MCU_TARGET}-short")
  imptrack_mcu_executable(${_pil_short} pil/pil_main.cpp)
  target_link_libraries(${_pil_short} PRIVATE imptrack_targets_common imptrack_hal_semihosting)
  target_compile_definitions(${_pil_short} PRIVATE IMPTRACK_TARGET_NAME="${IMPTRACK_MCU_TARGET}-short"
                             IMPTRACK_PIL_SHORT=1)
  # -fpeel-loops: GCC peels the controller's constant-trip loops (R = 2, N = 3) completely,
  # which drops the loop overhead and a memset of the x_c update buffer (measured: linear step
  # 434 -> 298 instructions); the reference images keep the plain -O2 of the toolchain files.
  target_compile_options(${_pil_short} PRIVATE -fstack-usage -fcallgraph-info=su -fpeel-loops)
  imptrack_firmware_rules(${_pil_short})
  add_custom_command(TARGET ${_pil_short} POST_BUILD
    COMMAND "${CMAKE_SIZE}" -A "$<TARGET_FILE:${_pil_short}>" > "$<TARGET_FILE_DIR:${_pil_short}>/${_pil_short}.size.txt"
    COMMAND "${CMAKE_NM}" -S --size-sort "$<TARGET_FILE:${_pil_short}>" > "$<TARGET_FILE_DIR:${_pil_short}>/${_pil_short}.nm.txt"
    VERBATIM)
endif()

# The board-port skeleton (board/board_port.hpp: CAN peripheral and timer stubs to fill in,
# board/board_main.cpp: the run-time on them). Built, never run: it keeps the skeleton compiling
# and linking under the firmware rules. No semihosting in a board image.
set(_board "imptrack_board_${IMPTRACK_MCU_TARGET}")
imptrack_mcu_executable(${_board} board/board_main.cpp)
target_link_libraries(${_board} PRIVATE imptrack_targets_common)
imptrack_firmware_rules(${_board})

foreach(rule malloc new printf sbrk exceptions)
  imptrack_mcu_executable(probe_${rule} probes/probe_${rule}.cpp)
  set_target_properties(probe_${rule} PROPERTIES EXCLUDE_FROM_ALL ON)
endforeach()
target_compile_options(probe_exceptions PRIVATE -fexceptions)
