find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_executable(imptrack-plant main.cpp)
target_link_libraries(imptrack-plant PRIVATE imptrack::model imptrack::hal_socketcan
  imptrack::sil_runtime CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(imptrack-plant PRIVATE -Wall -Wextra -Werror -Wshadow)
imptrack_install_tool(imptrack-plant)
