find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_executable(imptrack-plant main.cpp)
target_link_libraries(imptrack-plant PRIVATE imptrack::model imptrack::hal_socketcan
  imptrack::sil_cli CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(imptrack-plant PRIVATE imptrack::warnings)
imptrack_install_tool(imptrack-plant)
