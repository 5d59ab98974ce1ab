// Data files of the host tools (design specs, plot scripts) are found relative to the running
// executable, <exe dir>/IMPTRACK_DATA_REL/<name>: installed, that is
// <prefix>/bin/../share/imptrack; in the build tree CMake links the same layout beside each tool
// (imptrack_tool_data in tools/cmake/ImptrackInstall.cmake). No path is compiled in, so an
// installed tree needs no source or build tree and can be moved.
#pragma once

#include <filesystem>
#include <string>
#include <system_error>

#ifndef IMPTRACK_DATA_REL
#error "IMPTRACK_DATA_REL is set by the imptrack::tool_data target"
#endif

namespace imptrack::tools {

// The path of a shipped data file (it may not exist: callers report the path they tried).
inline std::string data_file(const std::string& name) {
  std::error_code ec;
  // /proc/self/exe is already resolved, so ".." below is the real parent directory. Without
  // /proc the path is taken from the working directory; the caller's error then names it.
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path dir = ec ? std::filesystem::current_path(ec) : exe.parent_path();
  return (dir / IMPTRACK_DATA_REL / name).lexically_normal().string();
}

}  // namespace imptrack::tools
