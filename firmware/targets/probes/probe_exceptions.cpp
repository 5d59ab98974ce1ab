// Link probe: must FAIL to link (exception support). Compiled with -fexceptions, as code that
// slipped past the firmware rules would be: the throw needs __cxa_allocate_exception /
// __cxa_throw, the catch __cxa_begin_catch and the personality routine. (The nano libstdc++ the
// images link is itself built without exceptions: its std::__throw_* call abort(), which fails
// to link too, for want of _exit/_kill.)
extern "C" [[noreturn]] void imptrack_target_fatal(const char*) {
  for (;;) {
  }
}
int main(int argc, char**) {
  try {
    if (argc > 100) throw 42;
  } catch (int) {
    return 1;
  }
  return 0;
}
