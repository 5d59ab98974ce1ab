// Link probe: must FAIL to link (exception support). With -fno-exceptions no throw can be
// written, but a library can still throw: libstdc++'s std::__throw_bad_alloc (what the
// allocating containers call) needs __cxa_allocate_exception / __cxa_throw.
#include <bits/functexcept.h>
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) { for (;;) {} }
int main(int argc, char**) {
  if (argc > 100) std::__throw_bad_alloc();
  return 0;
}
