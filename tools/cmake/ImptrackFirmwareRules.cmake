# The firmware rules, as compile options: code under firmware/ and hal/ (but not the host-only
# backends) is compiled with these, so the build proves them. Host tests include the same headers
# with exceptions on (GoogleTest needs them); the imptrack_firmware_check target below compiles
# every instantiation under the strict rules.
#
# The rules are the project's warning policy (imptrack::warnings, ImptrackWarnings.cmake:
# -Wall -Wextra -Werror -Wshadow) plus what firmware code must also satisfy: no exceptions, no
# RTTI, no implicit narrowing or float-to-double promotion, and float operations in source order.
include("${CMAKE_CURRENT_LIST_DIR}/ImptrackWarnings.cmake")

set(IMPTRACK_FIRMWARE_OPTIONS
    -fno-exceptions -fno-rtti
    -Wconversion -Wdouble-promotion -Wsign-conversion
    -ffp-contract=off)

# Applies the firmware rules to a target. The list is kept in a global property: a project that
# adds imptrack with add_subdirectory calls this from its own directory scope, where the variable
# above is not visible. Installed with the package (share/cmake/imptrack).
set_property(GLOBAL PROPERTY IMPTRACK_FIRMWARE_OPTIONS "${IMPTRACK_FIRMWARE_OPTIONS}")
function(imptrack_firmware_rules target)
  get_property(_options GLOBAL PROPERTY IMPTRACK_FIRMWARE_OPTIONS)
  target_link_libraries(${target} PRIVATE imptrack::warnings)
  target_compile_options(${target} PRIVATE ${_options})
endfunction()
