# Host tools: the design tool (tools/design), candump timing inspection (tools/timing).
foreach(dir design timing)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
