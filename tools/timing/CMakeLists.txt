# imptrack-timing: candump timing inspection.
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)

# The library: parsers (pure functions over a string_view, fuzzable), statistics, bus load.
add_library(imptrack_timing STATIC
  src/candump.cpp
  src/dbc.cpp
  src/histogram.cpp
  src/busload.cpp
  src/analyzer.cpp
  src/cli.cpp
  src/dbc_attributes.cpp
  src/schedule.cpp
  src/schedule_report.cpp
  src/log_mode.cpp)
add_library(imptrack::timing ALIAS imptrack_timing)
target_include_directories(imptrack_timing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(imptrack_timing PUBLIC nlohmann_json::nlohmann_json fmt::fmt PRIVATE CLI11::CLI11)
target_link_libraries(imptrack_timing PRIVATE imptrack::warnings)
# Stricter than the policy for the parsers (fuzzed input): no implicit narrowing.
target_compile_options(imptrack_timing PRIVATE -Wconversion -Wno-sign-conversion)

add_executable(imptrack-timing main.cpp schedule_main.cpp src/live.cpp)  # live.cpp: --live (streams, signals)
target_link_libraries(imptrack-timing PRIVATE imptrack::timing CLI11::CLI11)
target_link_libraries(imptrack-timing PRIVATE imptrack::warnings)
# --plot runs share/imptrack/plot_timing.py beside the executable (installed or built).
target_link_libraries(imptrack-timing PRIVATE imptrack::tool_data)
imptrack_tool_data(imptrack-timing "${CMAKE_CURRENT_SOURCE_DIR}/plot_timing.py" plot_timing.py)
imptrack_install_tool(imptrack-timing)
imptrack_tool_data(imptrack-timing "${CMAKE_CURRENT_SOURCE_DIR}/plot_schedule.py" plot_schedule.py)
