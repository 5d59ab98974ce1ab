# SIL tests (label sil) that need a real kernel vcan: run through sil/bus/with-vcan, which uses a
# private network namespace where the kernel has CAN and a small VM where it has not.
set(IMPTRACK_WITH_VCAN "${PROJECT_SOURCE_DIR}/sil/bus/with-vcan")

# hal_vcan_check: the SocketCAN backend against the kernel's vcan and the real candump.
add_executable(hal_vcan_check hal_vcan_check.cpp)
target_link_libraries(hal_vcan_check PRIVATE imptrack::hal_socketcan imptrack::hal_posix)
target_link_libraries(hal_vcan_check PRIVATE imptrack::warnings)

set(_out "${CMAKE_CURRENT_BINARY_DIR}/hal_vcan_check.out")
file(MAKE_DIRECTORY "${_out}")
imptrack_add_command_test(sil_hal_socketcan_vcan LABEL sil TIMEOUT 300
  COMMAND "${IMPTRACK_WITH_VCAN}" --timeout 240 --rw "${_out}" --
          $<TARGET_FILE:hal_vcan_check> --out "${_out}")
imptrack_add_command_test(sil_with_vcan_selftest LABEL sil TIMEOUT 400
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/with-vcan-selftest.sh" "${IMPTRACK_WITH_VCAN}" "${CMAKE_CURRENT_BINARY_DIR}/with-vcan-selftest.out")
# One VM (or namespace) at a time: they share the two cores with every other test.
set_tests_properties(sil_hal_socketcan_vcan sil_with_vcan_selftest PROPERTIES RESOURCE_LOCK vcan)

# The launcher's session logic (sil/launch: readiness handshake, failures named with their stderr,
# ordered stop, the kernel's receive lists) against stand-in programs; no bus, a few seconds.
imptrack_add_command_test(sil_launch_session LABEL sil TIMEOUT 60
  COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/launch_session.py")

# Error frames on the real kernel: injected with cansend (CAN_ERR_FLAG IDs), counted by the
# firmware process and seen by candump.
if(TARGET imptrack-fw-sil)
  imptrack_add_command_test(sil_error_frames LABEL sil TIMEOUT 300
    COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/error_frames.py" "${IMPTRACK_WITH_VCAN}"
            $<TARGET_FILE:imptrack-fw-sil> "${CMAKE_CURRENT_BINARY_DIR}/error-frames.out")
  set_tests_properties(sil_error_frames PROPERTIES RESOURCE_LOCK vcan)
endif()

# Outputs are all or nothing on a real bus: a plant without firmware fails without a CSV and
# with a "failed" summary; fw-sil and the proxy write their JSON under its name at exit.
if(TARGET imptrack-fw-sil)
  imptrack_add_command_test(sil_run_outputs LABEL sil TIMEOUT 300
    COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/run_outputs.py" "${IMPTRACK_WITH_VCAN}"
            $<TARGET_FILE:imptrack-plant> $<TARGET_FILE:imptrack-fw-sil>
            $<TARGET_FILE:imptrack-fault-proxy> "${CMAKE_CURRENT_BINARY_DIR}/run-outputs.out")
  set_tests_properties(sil_run_outputs PROPERTIES RESOURCE_LOCK vcan)
endif()

# The paths users take where the kernel has vcan, run inside one bus session whose kernel has
# CAN: with-vcan --backend netns and --backend native each driving a short lockstep SIL,
# --bus on a missing / down / non-CAN interface, and the README's vcan0 workflow (tools/run-sil
# --bus vcan0 watched by candump and by imptrack-timing --live, ended with Ctrl-C).
if(TARGET imptrack-fw-sil AND TARGET imptrack-plant AND TARGET imptrack-timing)
  imptrack_add_command_test(sil_user_paths LABEL sil TIMEOUT 1000
    COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/user-paths.sh" "${IMPTRACK_WITH_VCAN}" "${PROJECT_BINARY_DIR}"
            "${CMAKE_CURRENT_BINARY_DIR}/user-paths.out")
  set_tests_properties(sil_user_paths PROPERTIES RESOURCE_LOCK vcan)
endif()

# End-to-end SIL runs over a real kernel vcan (a network namespace, or the QEMU VM where the host
# kernel has no CAN): plant and firmware as separate processes, candump recording. They share
# the bus machinery and the machine's two cores, so they never run concurrently (RESOURCE_LOCK).
set(sil_env "IMPTRACK_BIN=${PROJECT_BINARY_DIR}" "IMPTRACK_ROOT=${PROJECT_SOURCE_DIR}")
foreach(t lockstep_box lockstep_nonlinear determinism realtime)
  imptrack_add_command_test(sil_${t} LABEL sil TIMEOUT 2400
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sil_e2e.sh ${t} ${CMAKE_CURRENT_BINARY_DIR}/out-${t})
  set_tests_properties(sil_${t} PROPERTIES ENVIRONMENT "${sil_env}" RESOURCE_LOCK vcan)
endforeach()

# imptrack-timing's consistency checks on the candump log of a real SIL run (the determinism
# test's first run).
set_tests_properties(sil_determinism PROPERTIES FIXTURES_SETUP sil_log)
add_test(NAME timing_real_sil_log COMMAND test_timing_sil_log)
set_tests_properties(timing_real_sil_log PROPERTIES LABELS "sil;timing" FIXTURES_REQUIRED sil_log
  ENVIRONMENT "IMPTRACK_SIL_CANDUMP_LOG=${CMAKE_CURRENT_BINARY_DIR}/out-determinism/a/candump.log")

# The in-process SIL (sil/inprocess) is bit-identical to the vcan lockstep: the same 9 scenarios
# run on the host (no VM) and compared with what sil_lockstep_box left over the real vcan (CSVs
# byte for byte, candump logs frame for frame; sil/inprocess/compare.py). 15 s (load 3) to 78 s (load 7) here.
if(TARGET imptrack-sil-inprocess)
  set_tests_properties(sil_lockstep_box PROPERTIES FIXTURES_SETUP sil_box)
  imptrack_add_command_test(sil_inprocess_equivalence LABEL sil TIMEOUT 600
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/inprocess_equivalence.sh $<TARGET_FILE:imptrack-plant>
            $<TARGET_FILE:imptrack-sil-inprocess> ${PROJECT_SOURCE_DIR}/sil/inprocess/compare.py
            ${CMAKE_CURRENT_BINARY_DIR}/out-lockstep_box/run
            ${CMAKE_CURRENT_BINARY_DIR}/out-inprocess-equivalence)
  set_tests_properties(sil_inprocess_equivalence PROPERTIES FIXTURES_REQUIRED sil_box)
  # The same on the nonlinear plant, against sil_lockstep_nonlinear's two scenarios.
  set_tests_properties(sil_lockstep_nonlinear PROPERTIES FIXTURES_SETUP sil_box_nonlinear)
  imptrack_add_command_test(sil_inprocess_equivalence_nonlinear LABEL sil TIMEOUT 600
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/inprocess_equivalence.sh $<TARGET_FILE:imptrack-plant>
            $<TARGET_FILE:imptrack-sil-inprocess> ${PROJECT_SOURCE_DIR}/sil/inprocess/compare.py
            ${CMAKE_CURRENT_BINARY_DIR}/out-lockstep_nonlinear/run
            ${CMAKE_CURRENT_BINARY_DIR}/out-inprocess-equivalence-nonlinear nonlinear)
  set_tests_properties(sil_inprocess_equivalence_nonlinear PROPERTIES
    FIXTURES_REQUIRED sil_box_nonlinear)
endif()

# The SIL driven by a design spec, in process (sil/plant/spec_plant.hpp): the step + sine and
# two-tone specs with their parameter sets track at the nominal q and every vertex, a reference
# outside the r = 2 set's class does not; a few seconds in all.
if(TARGET imptrack_sil_inprocess)
  imptrack_add_test(test_sil_spec.cpp LABEL sil LIBS imptrack::sil_inprocess TIMEOUT 120)
  target_compile_definitions(test_sil_spec PRIVATE
    IMPTRACK_SPEC_DIR="${PROJECT_SOURCE_DIR}/tools/design/specs")
endif()
# Output feedback in the SIL path, in process: the observer and the filtered difference parameter
# sets beside full state on the linear and the nonlinear plant, and the SENSOR velocity field not
# read (about a minute).
if(TARGET imptrack_sil_inprocess)
  imptrack_add_test(test_sil_observer.cpp LABEL sil LIBS imptrack::sil_inprocess imptrack::model
                    TIMEOUT 900)
endif()
# Sensor sets (the hydraulic axis without a velocity sensor) and the sensor models, in process:
# the estimator sets on it, a full-state set refusing it, realistic sensors over the box.
if(TARGET imptrack_sil_inprocess)
  imptrack_add_test(test_sil_sensor_set.cpp LABEL sil LIBS imptrack::sil_inprocess imptrack::model
                    TIMEOUT 900)
endif()
if(TARGET imptrack-sil-inprocess AND TARGET imptrack-fw-sil AND TARGET imptrack-plant)
  imptrack_add_command_test(sil_spec_bad_input LABEL sil TIMEOUT 60
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/spec_bad_input.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
endif()
# tools/run-sil --spec: the run-level summary.json names the parameter set and the spec (name,
# file, sha256), in process.
if(TARGET imptrack-sil-inprocess AND TARGET imptrack-fw-sil AND TARGET imptrack-plant)
  imptrack_add_command_test(sil_run_spec_summary LABEL sil TIMEOUT 300
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_sil_spec_summary.sh ${PROJECT_SOURCE_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/out-run-spec-summary)
endif()
# The spec-driven SIL over the real vcan is the in-process one: the step + sine spec (nominal,
# v2), the two-tone spec (v5) and the DC motor (v2), 20 s each in one VM boot, CSVs byte for byte
# and logs frame for frame (spec_equivalence.sh prints the VM's time).
if(TARGET imptrack-sil-inprocess AND TARGET imptrack-fw-sil AND TARGET imptrack-plant)
  imptrack_add_command_test(sil_spec_equivalence LABEL sil TIMEOUT 1200
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/spec_equivalence.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
            ${CMAKE_CURRENT_BINARY_DIR}/out-spec-equivalence)
  set_tests_properties(sil_spec_equivalence PROPERTIES RESOURCE_LOCK vcan)
  # Output feedback (the observer set) on the nonlinear plant over the real vcan, nominal and v5,
  # 20 s each in one VM boot, against the in-process runs (observer_equivalence.sh).
  imptrack_add_command_test(sil_observer_equivalence LABEL sil TIMEOUT 1200
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/observer_equivalence.sh ${PROJECT_SOURCE_DIR}
            ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/out-observer-equivalence)
  set_tests_properties(sil_observer_equivalence PROPERTIES RESOURCE_LOCK vcan)
endif()
