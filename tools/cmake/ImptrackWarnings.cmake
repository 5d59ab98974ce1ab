# The project's warning policy, one INTERFACE target for all code (C and C++): every target of
# this project links imptrack::warnings PRIVATE, and imptrack_check_warnings() (called at the end
# of the top-level CMakeLists.txt) fails the configure step naming any target that does not, so
# a new target cannot silently build with weaker warnings. The stricter firmware set
# (ImptrackFirmwareRules.cmake) is expressed on top of this target. Installed with the package
# (share/cmake/imptrack), so imptrack_firmware_rules() of an MCU project gets the same policy.
include_guard(GLOBAL)

set(IMPTRACK_WARNING_OPTIONS -Wall -Wextra -Werror -Wshadow)

# A normal (not imported) target is visible in every directory, so the guard also covers a
# project that finds the package more than once or adds the source tree with add_subdirectory.
if(NOT TARGET imptrack_warnings)
  add_library(imptrack_warnings INTERFACE)
  add_library(imptrack::warnings ALIAS imptrack_warnings)
  target_compile_options(imptrack_warnings INTERFACE ${IMPTRACK_WARNING_OPTIONS})
endif()

# Every compiled target below <dir> that does not link imptrack::warnings, into <out_var>.
function(_imptrack_targets_without_warnings dir out_var)
  set(_missing "")
  get_property(_targets DIRECTORY "${dir}" PROPERTY BUILDSYSTEM_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_type ${_t} TYPE)
    if(_type MATCHES "^(EXECUTABLE|STATIC_LIBRARY|SHARED_LIBRARY|MODULE_LIBRARY|OBJECT_LIBRARY)$")
      get_target_property(_libs ${_t} LINK_LIBRARIES)
      if(NOT "imptrack::warnings" IN_LIST _libs AND NOT "imptrack_warnings" IN_LIST _libs)
        list(APPEND _missing ${_t})
      endif()
    endif()
  endforeach()
  get_property(_subdirs DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
  foreach(_sub IN LISTS _subdirs)
    _imptrack_targets_without_warnings("${_sub}" _sub_missing)
    list(APPEND _missing ${_sub_missing})
  endforeach()
  set(${out_var} "${_missing}" PARENT_SCOPE)
endfunction()

# imptrack_check_warnings(): every compiled target of this project carries the warning policy.
function(imptrack_check_warnings)
  _imptrack_targets_without_warnings("${PROJECT_SOURCE_DIR}" _missing)
  if(_missing)
    list(JOIN _missing ", " _names)
    message(FATAL_ERROR "targets without the warning policy: ${_names}; add "
      "`target_link_libraries(<target> PRIVATE imptrack::warnings)` (tools/cmake/ImptrackWarnings.cmake)")
  endif()
endfunction()
