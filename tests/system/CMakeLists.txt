# End-to-end SIL runs over a real kernel vcan (a network namespace, or the QEMU VM where the host
# kernel has no CAN): plant and firmware as separate processes, candump recording. They share
# the bus machinery and the machine's two cores, so they never run concurrently (RESOURCE_LOCK).
set(sil_env "IMPTRACK_BIN=${PROJECT_BINARY_DIR}" "IMPTRACK_ROOT=${PROJECT_SOURCE_DIR}")
foreach(t lockstep_box determinism realtime)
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
