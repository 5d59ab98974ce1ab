// Link probe: must FAIL to link (_sbrk, the heap's system call).
extern "C" void* _sbrk(int);
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) {
  }
}
int main() {
  void* volatile p = _sbrk(64);
  (void)p;
  return 0;
}
