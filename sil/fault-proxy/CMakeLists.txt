# imptrack-fault-proxy: fault-injecting CAN gateway between the plant's and the firmware's
# interfaces, for the fault campaign (tests/fault/run-campaign).
#   imptrack::fault_rules   what the proxy does to each frame (rules.hpp), with no socket in it:
#                           driven by frames and a clock value, unit-tested
#                           (tests/unit/test_fault_rules.cpp)
#   imptrack-fault-proxy    options (options.cpp) and the wiring to two SocketCAN ports (main.cpp)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_library(imptrack_fault_rules STATIC rules.cpp)
add_library(imptrack::fault_rules ALIAS imptrack_fault_rules)
target_include_directories(imptrack_fault_rules PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(imptrack_fault_rules PUBLIC imptrack::firmware imptrack::hal imptrack::sil_cli
  imptrack::sil_runtime nlohmann_json::nlohmann_json)
target_link_libraries(imptrack_fault_rules PRIVATE imptrack::warnings)

add_executable(imptrack-fault-proxy main.cpp options.cpp)
target_link_libraries(imptrack-fault-proxy PRIVATE imptrack::fault_rules imptrack::sil_runtime
  CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(imptrack-fault-proxy PRIVATE imptrack::warnings)
imptrack_install_tool(imptrack-fault-proxy)
