add_library(imptrack_hal INTERFACE)
add_library(imptrack::hal ALIAS imptrack_hal)
target_include_directories(imptrack_hal INTERFACE "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>")
target_link_libraries(imptrack_hal INTERFACE imptrack::firmware)
