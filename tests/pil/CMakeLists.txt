# Processor-in-the-loop tests (label `pil`): the host test build drives the cross builds
# (presets cortex-m4f and cortex-m0plus, build/<preset>/ in the source tree), runs the images in
# qemu-system-arm with semihosting and compares them with the host build of the same code.
#
#   pil.build.<target>      cross-configure (first time) and build the preset       (fixture)
#   pil.symbols.<target>    no heap / new / exception / RTTI / stdio symbols in the image
#   pil.link_rules.<target> link probes that use those facilities must fail to link
#   pil.compare.<target>.<machine>   bit-identical command sequence, target vs host
#   pil.count.<target>      instructions per step / cycle from a QEMU execution trace
#   pil.*.cortex-m0plus-short  the same for the Cortex-M0+ short-coefficient image
#   pil.report              tools/mcu-report: flash/RAM, stack, instruction counts (JSON + table)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_program(IMPTRACK_QEMU_ARM qemu-system-arm)
find_program(IMPTRACK_ARM_GXX arm-none-eabi-g++)
if(NOT IMPTRACK_QEMU_ARM OR NOT IMPTRACK_ARM_GXX)
  message(WARNING "tests/pil: qemu-system-arm or arm-none-eabi-g++ missing; PIL tests not registered")
  return()
endif()

# The host side: same controller, parameters and cycle code as the images.
add_executable(pil_host pil_host.cpp)
target_include_directories(pil_host PRIVATE "${PROJECT_SOURCE_DIR}/firmware/targets/common/include")
target_link_libraries(pil_host PRIVATE imptrack::firmware imptrack::hal)
target_link_libraries(pil_host PRIVATE imptrack::warnings)
target_compile_options(pil_host PRIVATE -ffp-contract=off)

set(_pil "${CMAKE_CURRENT_SOURCE_DIR}/pil.py")
set(_src "${PROJECT_SOURCE_DIR}")
# target -> QEMU machines: the Cortex-M4F image on mps2-an386 (Cortex-M4 with FPU); the
# Cortex-M0+ image on microbit (a Cortex-M0 core model, ARMv6-M like the M0+, so any v7-M
# instruction would fault) and on mps2-an385 (Cortex-M3) as a second machine.
set(_machines_cortex-m4f mps2-an386)
set(_machines_cortex-m0plus microbit mps2-an385)
set(_count_machine_cortex-m4f mps2-an386)
set(_count_machine_cortex-m0plus microbit)

foreach(target cortex-m4f cortex-m0plus)
  imptrack_add_command_test(pil.build.${target} LABEL pil TIMEOUT 900
    COMMAND ${Python3_EXECUTABLE} ${_pil} build --source ${_src} --target ${target})
  set_tests_properties(pil.build.${target} PROPERTIES FIXTURES_SETUP pil_${target}
                       RESOURCE_LOCK pil_build_${target})

  imptrack_add_command_test(pil.symbols.${target} LABEL pil
    COMMAND ${Python3_EXECUTABLE} ${_pil} symbols --source ${_src} --target ${target})
  imptrack_add_command_test(pil.link_rules.${target} LABEL pil
    COMMAND ${Python3_EXECUTABLE} ${_pil} probes --source ${_src} --target ${target})
  set_tests_properties(pil.symbols.${target} pil.link_rules.${target} PROPERTIES
                       FIXTURES_REQUIRED pil_${target})
  # The probes build in the cross build tree: not at the same time as the build itself.
  set_tests_properties(pil.link_rules.${target} PROPERTIES RESOURCE_LOCK pil_build_${target})

  foreach(machine ${_machines_${target}})
    imptrack_add_command_test(pil.compare.${target}.${machine} LABEL pil
      COMMAND ${Python3_EXECUTABLE} ${_pil} compare --source ${_src} --target ${target}
              --machine ${machine} --host-tool $<TARGET_FILE:pil_host>)
    set_tests_properties(pil.compare.${target}.${machine} PROPERTIES
                         FIXTURES_REQUIRED pil_${target} FIXTURES_SETUP pil_counted_${target}
                         RESOURCE_LOCK pil_run_${target}_${machine})
  endforeach()

  imptrack_add_command_test(pil.count.${target} LABEL pil
    COMMAND ${Python3_EXECUTABLE} ${_pil} count --source ${_src} --target ${target}
            --machine ${_count_machine_${target}} --host-tool $<TARGET_FILE:pil_host>)
  set_tests_properties(pil.count.${target} PROPERTIES FIXTURES_REQUIRED pil_${target}
                       FIXTURES_SETUP pil_counted_${target}
                       RESOURCE_LOCK pil_run_${target}_${_count_machine_${target}})
endforeach()

# The Cortex-M0+ short-coefficient image (imptrack/arith_short.hpp), built by the same preset:
# bit-identical to the host build of the same policy on both machines, symbols, counts.
imptrack_add_command_test(pil.symbols.cortex-m0plus-short LABEL pil
  COMMAND ${Python3_EXECUTABLE} ${_pil} symbols --source ${_src} --target cortex-m0plus --policy short)
set_tests_properties(pil.symbols.cortex-m0plus-short PROPERTIES FIXTURES_REQUIRED pil_cortex-m0plus)
foreach(machine ${_machines_cortex-m0plus})
  imptrack_add_command_test(pil.compare.cortex-m0plus-short.${machine} LABEL pil
    COMMAND ${Python3_EXECUTABLE} ${_pil} compare --source ${_src} --target cortex-m0plus --policy short
            --machine ${machine} --host-tool $<TARGET_FILE:pil_host>)
  set_tests_properties(pil.compare.cortex-m0plus-short.${machine} PROPERTIES
                       FIXTURES_REQUIRED pil_cortex-m0plus FIXTURES_SETUP pil_counted_cortex-m0plus-short
                       RESOURCE_LOCK pil_run_cortex-m0plus-short_${machine})
endforeach()
imptrack_add_command_test(pil.count.cortex-m0plus-short LABEL pil
  COMMAND ${Python3_EXECUTABLE} ${_pil} count --source ${_src} --target cortex-m0plus --policy short
          --machine ${_count_machine_cortex-m0plus} --host-tool $<TARGET_FILE:pil_host>)
set_tests_properties(pil.count.cortex-m0plus-short PROPERTIES FIXTURES_REQUIRED pil_cortex-m0plus
                     FIXTURES_SETUP pil_counted_cortex-m0plus-short
                     RESOURCE_LOCK pil_run_cortex-m0plus-short_${_count_machine_cortex-m0plus})

imptrack_add_command_test(pil.report LABEL pil
  COMMAND ${Python3_EXECUTABLE} ${_src}/tools/mcu-report --source ${_src}
          --json ${CMAKE_CURRENT_BINARY_DIR}/mcu-report.json)
set_tests_properties(pil.report PROPERTIES
  FIXTURES_REQUIRED "pil_cortex-m4f;pil_cortex-m0plus;pil_counted_cortex-m4f;pil_counted_cortex-m0plus;pil_counted_cortex-m0plus-short")
