# Fault-injection campaign (label fault): plant (vcan0) <-> imptrack-fault-proxy <-> firmware
# (vcan1) inside sil/bus/with-vcan (two interfaces; a QEMU VM where the kernel has no CAN).
# One test runs the whole campaign once (one VM boot, a fixture); one test per case then asserts
# that case's row of the results table (tools/fault-report --case NAME), so `ctest -L fault`
# shows every case's verdict. Needs imptrack-fw-sil (built only when the generated parameter
# header exists) and imptrack-fault-proxy (sil/fault-proxy, added in sil/CMakeLists.txt).
#
# Bus-paced on plant time by default (run-campaign --fw-mode sync: a SYNC frame per plant step),
# so the verdicts do not depend on the speed or load of the host or of the TCG VM.
#   IMPTRACK_FAULT_FW          firmware binary (default: the tree's imptrack-fw-sil)
#   IMPTRACK_FAULT_PLANT_RATE  plant step rate, Hz = the firmware parameters' design rate
#   IMPTRACK_FAULT_FW_MODE     sync (default) | realtime (needs a host holding the rate)
#   IMPTRACK_FAULT_FW_RATE     realtime mode: firmware cycle rate on the wall clock, Hz
set(IMPTRACK_FAULT_PLANT_RATE 1000 CACHE STRING "fault campaign: plant step rate (Hz)")
set(IMPTRACK_FAULT_FW_RATE 1000 CACHE STRING "fault campaign: firmware cycle rate (Hz)")
set(IMPTRACK_FAULT_FW_MODE sync CACHE STRING "fault campaign: sync | realtime")
set(IMPTRACK_FAULT_FW "" CACHE FILEPATH "fault campaign: firmware binary (default imptrack-fw-sil)")

if(NOT TARGET imptrack-plant OR NOT TARGET imptrack-fault-proxy)
  message(STATUS "fault campaign not registered: imptrack-plant or imptrack-fault-proxy missing")
  return()
endif()
if(IMPTRACK_FAULT_FW)
  set(_fw "${IMPTRACK_FAULT_FW}")
elseif(TARGET imptrack-fw-sil)
  set(_fw "$<TARGET_FILE:imptrack-fw-sil>")
else()
  message(STATUS "fault campaign not registered: imptrack-fw-sil missing (no parameter header)")
  return()
endif()

set(_out "${CMAKE_CURRENT_BINARY_DIR}/campaign")
# The case names come from the case table the driver runs (one list, no copy to keep in step).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cases.json")
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/cases.json" _table)
string(JSON _n LENGTH "${_table}" cases)
math(EXPR _last "${_n} - 1")
set(_cases "")
foreach(i RANGE ${_last})
  string(JSON _name GET "${_table}" cases ${i} name)
  list(APPEND _cases "${_name}")
endforeach()

# The campaign itself: every case x 8000 plant steps in one VM (measured: see README).
imptrack_add_command_test(fault_campaign LABEL fault TIMEOUT 3600
  COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/run-campaign" --no-report
          --fw "${_fw}" --plant $<TARGET_FILE:imptrack-plant>
          --proxy $<TARGET_FILE:imptrack-fault-proxy> --out "${_out}"
          --plant-rate ${IMPTRACK_FAULT_PLANT_RATE} --fw-rate ${IMPTRACK_FAULT_FW_RATE}
          --fw-mode ${IMPTRACK_FAULT_FW_MODE})
set_tests_properties(fault_campaign PROPERTIES RESOURCE_LOCK vcan FIXTURES_SETUP fault_campaign)

foreach(c IN LISTS _cases)
  imptrack_add_command_test(fault_${c} LABEL fault TIMEOUT 60
    COMMAND /usr/bin/python3 "${PROJECT_SOURCE_DIR}/tools/fault-report" "${_out}" --case ${c})
  set_tests_properties(fault_${c} PROPERTIES FIXTURES_REQUIRED fault_campaign RESOURCE_LOCK vcan)
endforeach()
