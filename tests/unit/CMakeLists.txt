# The tree is formatted as tools/format (.clang-format, clang-format-14) formats it.
imptrack_add_command_test(format_check LABEL unit TIMEOUT 300 COMMAND ${PROJECT_SOURCE_DIR}/tools/format --check)
imptrack_add_test(test_fixed.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_controller.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_controller_reference.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_controller_fixed.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_estimator.cpp LABEL unit LIBS imptrack::firmware Eigen3::Eigen)
imptrack_add_test(test_estimator_header.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_axis_estimator.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_closed_loop.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_model.cpp LABEL unit LIBS imptrack::model)
imptrack_add_test(test_nonlinear_actuator.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
imptrack_add_test(test_nonlinear_checks.cpp LABEL unit LIBS imptrack::model imptrack::sil_inprocess)
imptrack_add_test(test_protocol.cpp LABEL unit LIBS imptrack::firmware)
target_compile_definitions(test_protocol PRIVATE
  IMPTRACK_DBC_PATH="${PROJECT_SOURCE_DIR}/firmware/protocol/imptrack.dbc"
  IMPTRACK_PROTOCOL_DIR="${PROJECT_SOURCE_DIR}/firmware/protocol")
imptrack_add_test(test_e2e.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_wide_mul.cpp LABEL unit LIBS imptrack::firmware)
if(EXISTS "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_1khz.hpp")
  imptrack_add_test(test_generated_design.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
endif()
# HAL: the fake bus, the SocketCAN backend's error paths and its receive/send machinery over a
# socketpair (no kernel CAN needed), and the clock.
imptrack_add_test(test_hal_fake.cpp LABEL unit LIBS imptrack::hal_fake)
imptrack_add_test(test_hal_inprocess.cpp LABEL unit LIBS imptrack::hal_inprocess)
imptrack_add_test(test_hal_socketcan.cpp LABEL unit LIBS imptrack::hal_socketcan)
imptrack_add_test(test_hal_clock.cpp LABEL unit LIBS imptrack::hal_posix)
imptrack_add_test(test_axis.cpp LABEL unit LIBS imptrack::firmware)
target_include_directories(test_axis PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
# The axis's stages (firmware/include/imptrack/app/), each on its own.
imptrack_add_test(test_receiver.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_plausibility.cpp LABEL unit LIBS imptrack::firmware)
imptrack_add_test(test_supervisor.cpp LABEL unit LIBS imptrack::firmware)
# The firmware's run-time (firmware/include/imptrack/app/node.hpp) on the fake bus and clock.
imptrack_add_test(test_node.cpp LABEL unit LIBS imptrack::firmware imptrack::hal_fake)
target_include_directories(test_node PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
# The fault proxy's rules (sil/fault-proxy/rules.hpp) on frame sequences, no socket.
if(TARGET imptrack::fault_rules)
  imptrack_add_test(test_fault_rules.cpp LABEL unit LIBS imptrack::fault_rules)
endif()

# Bad input to the SIL programs, one ctest case per class (sil_bad_input.py): refused before
# any bus is opened (or, for the bus class, on an interface that does not exist), so no vcan is
# needed and the host-asan preset runs them under ASan + UBSan.
if(TARGET imptrack-plant AND TARGET imptrack-fw-sil AND TARGET imptrack-fault-proxy)
  foreach(cls nonfinite out_of_range counts inconsistent usage help unwritable_output
              bus_unavailable)
    imptrack_add_command_test(sil_bad_input_${cls} LABEL unit TIMEOUT 300
      COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sil_bad_input.py --case ${cls}
              --plant $<TARGET_FILE:imptrack-plant> --fw $<TARGET_FILE:imptrack-fw-sil>
              --proxy $<TARGET_FILE:imptrack-fault-proxy>
              --work ${CMAKE_CURRENT_BINARY_DIR}/sil_bad_input)
  endforeach()
endif()
# imptrack-plant --linearize: the nonlinear model's Jacobian is the paper's eq. 23 over the box.
if(TARGET imptrack-plant)
  imptrack_add_command_test(plant_linearize LABEL unit TIMEOUT 120
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/plant_linearize.py
            --plant $<TARGET_FILE:imptrack-plant> --work ${CMAKE_CURRENT_BINARY_DIR}/plant_linearize)
endif()
if(EXISTS "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_1khz.hpp")
  imptrack_add_test(test_controller_short.cpp LABEL unit LIBS imptrack::firmware imptrack::model)
endif()
# tools/run-sil and tools/sil/sil-report.py on bad input: refused before any build or VM boot
# (no bus needed), exit 2, the option or file named, nothing written; the failed-run summary.
imptrack_add_command_test(run_sil_bad_input LABEL unit TIMEOUT 300
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_sil_bad_input.sh ${PROJECT_SOURCE_DIR})
# tools/sil/sil-report.py on synthetic run folders (no bus): plant model in summary.json, both
# models drawn, what each figure shows (deviation panels, reference overlay, |e| envelope).
imptrack_add_command_test(sil_report_figures LABEL unit TIMEOUT 300
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sil_report_figures.py ${PROJECT_SOURCE_DIR})
# The SIL runtime (sil/common): ready handshake over a pipe, launch option ranges, realtime report.
if(TARGET imptrack_sil_runtime)
  imptrack_add_test(test_sil_runtime.cpp LABEL unit LIBS imptrack::sil_runtime imptrack::hal_fake)
endif()
# imptrack-plant's loop on the in-process fake bus (the loop is generic over hal::CanPort).
if(TARGET imptrack_plant_parts)
  imptrack_add_test(test_sil_runtime_plant_loop.cpp LABEL unit
    LIBS imptrack::plant_parts imptrack::hal_fake)
endif()
# The in-process SIL's equivalence comparison (sil/inprocess/compare.py) detects a different run
# (another q, one flipped bit in the log or a CSV, a missing frame) and keeps its exclusion rule
# (an idle STATUS); short in-process runs, no bus. The comparison against the vcan lockstep is
# tests/sil (sil_inprocess_equivalence).
if(TARGET imptrack-sil-inprocess)
  imptrack_add_command_test(sil_inprocess_compare_detects LABEL unit TIMEOUT 120
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/inprocess_compare_check.py
            --prog $<TARGET_FILE:imptrack-sil-inprocess>
            --compare ${PROJECT_SOURCE_DIR}/sil/inprocess/compare.py
            --work ${CMAKE_CURRENT_BINARY_DIR}/inprocess_compare)
endif()
# The sweep definition of imptrack-sweep (sil/sweep/definition.hpp): parsing, refusals, grids and
# counter-based random draws (no simulator; the end-to-end sweeps are tests/sweep).
if(TARGET imptrack_sweep_core)
  imptrack_add_test(test_sweep_definition.cpp LABEL unit LIBS imptrack::sweep_core)
endif()
