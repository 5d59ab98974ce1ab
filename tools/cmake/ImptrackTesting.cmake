# One helper registers every test: the file name becomes the executable and the test prefix,
# GoogleTest cases are discovered individually, and each gets a label (unit, sil, pil, fuzz,
# fault, ...) so that `ctest -L unit` selects a suite.
find_package(GTest REQUIRED)
include(GoogleTest)

# imptrack_add_test(<source.cpp> LABEL <label> [LIBS <targets...>] [TIMEOUT <s>])
function(imptrack_add_test source)
  cmake_parse_arguments(T "" "LABEL;TIMEOUT" "LIBS" ${ARGN})
  if(NOT T_LABEL)
    message(FATAL_ERROR "imptrack_add_test(${source}): LABEL is required")
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_link_libraries(${name} PRIVATE GTest::gtest_main ${T_LIBS})
  target_link_libraries(${name} PRIVATE imptrack::warnings)
  target_compile_options(${name} PRIVATE -ffp-contract=off)
  gtest_discover_tests(${name}
    TEST_PREFIX "${name}."
    PROPERTIES LABELS "${T_LABEL}" TIMEOUT ${T_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
endfunction()

# imptrack_add_command_test(<name> LABEL <label> COMMAND <cmd...> [TIMEOUT <s>])
# For tests that are programs or scripts rather than GoogleTest cases (SIL runs, PIL in QEMU).
function(imptrack_add_command_test name)
  cmake_parse_arguments(T "" "LABEL;TIMEOUT" "COMMAND" ${ARGN})
  if(NOT T_LABEL OR NOT T_COMMAND)
    message(FATAL_ERROR "imptrack_add_command_test(${name}): LABEL and COMMAND are required")
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  add_test(NAME ${name} COMMAND ${T_COMMAND})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABEL}" TIMEOUT ${T_TIMEOUT})
endfunction()
