find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_executable(imptrack-fw-sil main.cpp)
target_link_libraries(imptrack-fw-sil PRIVATE imptrack::firmware imptrack::hal_socketcan
  imptrack::sil_runtime CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(imptrack-fw-sil PRIVATE imptrack::warnings)
imptrack_install_tool(imptrack-fw-sil)
