# HAL unit tests (label unit): the fake bus, the SocketCAN backend's error paths and its
# receive/send machinery over a socketpair (no kernel CAN needed), and the clock.
# Included by tests/CMakeLists.txt once "hal" is in its list, and meanwhile by
# tests/sil/CMakeLists.txt; the guard keeps the targets from being defined twice.
get_property(_imptrack_hal_tests_done GLOBAL PROPERTY IMPTRACK_HAL_TESTS_DEFINED)
if(_imptrack_hal_tests_done)
  return()
endif()
set_property(GLOBAL PROPERTY IMPTRACK_HAL_TESTS_DEFINED TRUE)

imptrack_add_test(test_hal_fake.cpp LABEL unit LIBS imptrack::hal_fake)
imptrack_add_test(test_hal_socketcan.cpp LABEL unit LIBS imptrack::hal_socketcan)
imptrack_add_test(test_hal_clock.cpp LABEL unit LIBS imptrack::hal_posix)
