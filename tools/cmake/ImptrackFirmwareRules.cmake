# The firmware rules, as compile options: code under firmware/ and hal/ (but not the host-only
# backends) is compiled with these, so the build proves them. Host tests include the same headers
# with exceptions on (GoogleTest needs them); the imptrack_firmware_check target below compiles
# every instantiation under the strict rules.
set(IMPTRACK_FIRMWARE_OPTIONS
    -fno-exceptions -fno-rtti
    -Wall -Wextra -Werror -Wshadow -Wconversion -Wdouble-promotion -Wsign-conversion
    -ffp-contract=off)

# Applies the firmware rules to a target.
function(imptrack_firmware_rules target)
  target_compile_options(${target} PRIVATE ${IMPTRACK_FIRMWARE_OPTIONS})
endfunction()
