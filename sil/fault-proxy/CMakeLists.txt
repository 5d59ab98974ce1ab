# imptrack-fault-proxy: fault-injecting CAN gateway between the plant's and the firmware's
# interfaces, for the fault campaign (tests/fault/run-campaign).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_executable(imptrack-fault-proxy main.cpp)
target_link_libraries(imptrack-fault-proxy PRIVATE imptrack::firmware imptrack::hal_socketcan
  imptrack::sil_cli CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(imptrack-fault-proxy PRIVATE imptrack::warnings)
imptrack_install_tool(imptrack-fault-proxy)
