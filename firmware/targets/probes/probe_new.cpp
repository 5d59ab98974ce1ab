// Link probe: must FAIL to link (operator new/delete).
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) {
  }
}
int main() {
  int* volatile p = new int(3);
  delete p;
  return 0;
}
