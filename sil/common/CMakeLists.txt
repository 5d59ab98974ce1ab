# The SIL programs' shared layer.
#   imptrack::sil_cli      option checks, exit codes and all-or-nothing output files (header only:
#                          include/imptrack/sil/cli.hpp).
#   imptrack::sil_runtime  the runtime every SIL program shares (include/imptrack/sil/runtime.hpp,
#                          README.md): stop signals, --sched-fifo / --mlockall / --ready-fd, the
#                          SocketCAN port with its error message, payload frames, idle timeout.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
add_library(imptrack_sil_cli INTERFACE)
add_library(imptrack::sil_cli ALIAS imptrack_sil_cli)
target_include_directories(imptrack_sil_cli INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(imptrack_sil_cli INTERFACE CLI11::CLI11)

add_library(imptrack_sil_runtime STATIC src/runtime.cpp)
add_library(imptrack::sil_runtime ALIAS imptrack_sil_runtime)
target_link_libraries(imptrack_sil_runtime PUBLIC imptrack::sil_cli imptrack::firmware
  imptrack::hal_socketcan imptrack::hal_posix nlohmann_json::nlohmann_json)
target_link_libraries(imptrack_sil_runtime PRIVATE imptrack::warnings)
