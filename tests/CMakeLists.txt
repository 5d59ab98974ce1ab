# Test suites, one folder per label. Every test is registered with imptrack_add_test (GoogleTest)
# or imptrack_add_command_test (programs and scripts); see tools/cmake/ImptrackTesting.cmake.
# tests/fault (the fault-injection campaign over vcan) is not registered yet: its cases do not
# all pass in the TCG VM (see tools/fault-report and the issue notes); run it by hand with
# tests/fault/run-campaign.
foreach(dir unit hal design timing sil system pil fuzz)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
