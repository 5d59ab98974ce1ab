// Link probe: must FAIL to link (stdio).
#include <cstdio>
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) {
  }
}
int main() {
  std::printf("%d\n", 42);
  return 0;
}
