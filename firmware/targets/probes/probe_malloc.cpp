// Link probe: must FAIL to link (heap). Built on demand by tests/pil (target probe_malloc).
#include <cstdlib>
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) {
  }
}
int main() {
  void* volatile p = std::malloc(16);
  std::free(p);
  return 0;
}
