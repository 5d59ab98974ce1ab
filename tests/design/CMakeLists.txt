# Design tool tests (label: design).
find_package(nlohmann_json REQUIRED)
set(_spec "${PROJECT_SOURCE_DIR}/tools/design/specs/hydraulic.toml")
imptrack_add_test(test_design.cpp LABEL design TIMEOUT 600
  LIBS imptrack::design_core imptrack::model imptrack::firmware nlohmann_json::nlohmann_json)
target_compile_definitions(test_design PRIVATE IMPTRACK_SPEC="${_spec}"
                           IMPTRACK_DESIGN_TOOL="$<TARGET_FILE:imptrack_design>")
add_dependencies(test_design imptrack_design)  # Report.* runs the tool
imptrack_add_command_test(design_bad_input LABEL design
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/bad_input.sh" $<TARGET_FILE:imptrack_design> "${_spec}")
imptrack_add_command_test(design_header_matches_tool LABEL design TIMEOUT 900
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_header.sh" $<TARGET_FILE:imptrack_design> "${_spec}"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_1khz.hpp")
# The other reference classes: each shipped spec against its checked-in header.
foreach(_cls step_sine two_tone)
  imptrack_add_command_test(design_header_matches_tool_${_cls} LABEL design TIMEOUT 900
    COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_header.sh" $<TARGET_FILE:imptrack_design>
            "${PROJECT_SOURCE_DIR}/tools/design/specs/hydraulic_${_cls}.toml"
            "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_${_cls}_1khz.hpp")
endforeach()
# The second plant (a DC-motor position servo) against its checked-in header.
imptrack_add_command_test(design_header_matches_tool_dc_motor LABEL design TIMEOUT 900
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_header.sh" $<TARGET_FILE:imptrack_design>
          "${PROJECT_SOURCE_DIR}/tools/design/specs/dc_motor.toml"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/dc_motor_1khz.hpp")
foreach(_sub paper analyze synthesize)
  imptrack_add_command_test(design_help_${_sub} LABEL design COMMAND $<TARGET_FILE:imptrack_design> ${_sub} --help)
endforeach()
imptrack_add_test(test_header_closed_loop.cpp LABEL design LIBS imptrack::model imptrack::firmware)
imptrack_add_test(test_class_headers.cpp LABEL design LIBS imptrack::model imptrack::firmware)
imptrack_add_test(test_output_feedback.cpp LABEL design
  LIBS imptrack::design_core imptrack::model imptrack::firmware)
target_compile_definitions(test_output_feedback PRIVATE IMPTRACK_SPEC="${_spec}")
imptrack_add_command_test(design_estimator_header LABEL design TIMEOUT 600
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/estimator_header.sh" $<TARGET_FILE:imptrack_design> "${_spec}"
          "${CMAKE_CXX_COMPILER}" "${PROJECT_SOURCE_DIR}/firmware/include")
# The observer set's headers (the shipped gains, position and load pressure measured: controller
# and estimator) against the tool's output.
imptrack_add_command_test(design_estimator_header_matches_tool LABEL design TIMEOUT 900
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_estimator_header.sh" $<TARGET_FILE:imptrack_design>
          "${PROJECT_SOURCE_DIR}/tools/design/specs/hydraulic_observer.toml" "${_spec}"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_1khz.hpp"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_observer_1khz.hpp"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_observer_1khz_estimator.hpp")
# The difference set's estimator header (the filtered difference, same spec and gains; its
# controller header is the observer set's) against the tool's output.
imptrack_add_command_test(design_difference_header_matches_tool LABEL design TIMEOUT 900
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_difference_header.sh" $<TARGET_FILE:imptrack_design>
          "${PROJECT_SOURCE_DIR}/tools/design/specs/hydraulic_observer.toml"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_1khz.hpp"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_observer_1khz.hpp"
          "${PROJECT_SOURCE_DIR}/firmware/include/imptrack/params/hydraulic_difference_1khz_estimator.hpp")
