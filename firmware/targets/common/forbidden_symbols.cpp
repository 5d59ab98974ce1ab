// The firmware rules, enforced at link time: no heap, no C++ new/delete, no exceptions, no
// stdio. This object defines every entry point of those facilities; each definition calls a
// symbol that exists nowhere. With -ffunction-sections and --gc-sections an unused definition
// is discarded and costs nothing; as soon as anything in the image (our code or a library
// member) references one of them, the linker keeps it and fails with
//   undefined reference to `imptrack_firmware_rule_violated_<rule>_<symbol>'
// Because these are definitions in an object file, they win over newlib's and libstdc++'s
// archive members, which are therefore never pulled in for these names.
//
// tests/pil checks this both ways: the images' symbol tables contain none of these facilities,
// and the link probes in firmware/targets/probes/ (which do use them) fail to link.
#include <cstddef>
#include <new>

#define IMPTRACK_VIOLATION(tag) imptrack_firmware_rule_violated_##tag

#define IMPTRACK_FORBID_C(ret, name, params, tag)         \
  extern "C" [[noreturn]] void IMPTRACK_VIOLATION(tag)(); \
  extern "C" ret name params { IMPTRACK_VIOLATION(tag)(); }

namespace std {
struct type_info;
}
struct _reent;
struct __FILE;
using imptrack_file = __FILE;

// Heap.
IMPTRACK_FORBID_C(void*, malloc, (std::size_t), heap_malloc)
IMPTRACK_FORBID_C(void, free, (void*), heap_free)
IMPTRACK_FORBID_C(void*, calloc, (std::size_t, std::size_t), heap_calloc)
IMPTRACK_FORBID_C(void*, realloc, (void*, std::size_t), heap_realloc)
IMPTRACK_FORBID_C(void*, memalign, (std::size_t, std::size_t), heap_memalign)
IMPTRACK_FORBID_C(void*, _malloc_r, (_reent*, std::size_t), heap_malloc_r)
IMPTRACK_FORBID_C(void, _free_r, (_reent*, void*), heap_free_r)
IMPTRACK_FORBID_C(void*, _calloc_r, (_reent*, std::size_t, std::size_t), heap_calloc_r)
IMPTRACK_FORBID_C(void*, _realloc_r, (_reent*, void*, std::size_t), heap_realloc_r)
IMPTRACK_FORBID_C(void*, _sbrk, (int), heap_sbrk)
IMPTRACK_FORBID_C(void*, _sbrk_r, (_reent*, int), heap_sbrk_r)

// Exceptions and the unwinder.
IMPTRACK_FORBID_C(void*, __cxa_allocate_exception, (std::size_t), exceptions_cxa_allocate_exception)
IMPTRACK_FORBID_C(void, __cxa_free_exception, (void*), exceptions_cxa_free_exception)
IMPTRACK_FORBID_C(void, __cxa_throw, (void*, std::type_info*, void (*)(void*)),
                  exceptions_cxa_throw)
IMPTRACK_FORBID_C(void, __cxa_rethrow, (), exceptions_cxa_rethrow)
IMPTRACK_FORBID_C(void*, __cxa_begin_catch, (void*), exceptions_cxa_begin_catch)
IMPTRACK_FORBID_C(void, __cxa_end_catch, (), exceptions_cxa_end_catch)
IMPTRACK_FORBID_C(int, __gxx_personality_v0, (), exceptions_gxx_personality_v0)
IMPTRACK_FORBID_C(void, _Unwind_Resume, (void*), exceptions_unwind_resume)
IMPTRACK_FORBID_C(int, _Unwind_RaiseException, (void*), exceptions_unwind_raise_exception)
IMPTRACK_FORBID_C(int, __cxa_atexit, (void (*)(void*), void*, void*), static_destructors_cxa_atexit)
IMPTRACK_FORBID_C(int, atexit, (void (*)()), static_destructors_atexit)

// stdio and the newlib system-call layer under it.
IMPTRACK_FORBID_C(int, printf, (const char*, ...), stdio_printf)
IMPTRACK_FORBID_C(int, iprintf, (const char*, ...), stdio_iprintf)
IMPTRACK_FORBID_C(int, fprintf, (imptrack_file*, const char*, ...), stdio_fprintf)
IMPTRACK_FORBID_C(int, sprintf, (char*, const char*, ...), stdio_sprintf)
IMPTRACK_FORBID_C(int, snprintf, (char*, std::size_t, const char*, ...), stdio_snprintf)
IMPTRACK_FORBID_C(int, vprintf, (const char*, __builtin_va_list), stdio_vprintf)
IMPTRACK_FORBID_C(int, vfprintf, (imptrack_file*, const char*, __builtin_va_list), stdio_vfprintf)
IMPTRACK_FORBID_C(int, vsnprintf, (char*, std::size_t, const char*, __builtin_va_list),
                  stdio_vsnprintf)
IMPTRACK_FORBID_C(int, puts, (const char*), stdio_puts)
IMPTRACK_FORBID_C(int, fputs, (const char*, imptrack_file*), stdio_fputs)
IMPTRACK_FORBID_C(int, putchar, (int), stdio_putchar)
IMPTRACK_FORBID_C(int, fputc, (int, imptrack_file*), stdio_fputc)
IMPTRACK_FORBID_C(std::size_t, fwrite, (const void*, std::size_t, std::size_t, imptrack_file*),
                  stdio_fwrite)
IMPTRACK_FORBID_C(std::size_t, fread, (void*, std::size_t, std::size_t, imptrack_file*),
                  stdio_fread)
IMPTRACK_FORBID_C(imptrack_file*, fopen, (const char*, const char*), stdio_fopen)
IMPTRACK_FORBID_C(int, fflush, (imptrack_file*), stdio_fflush)
IMPTRACK_FORBID_C(int, _write, (int, const void*, std::size_t), stdio_write)
IMPTRACK_FORBID_C(int, _read, (int, void*, std::size_t), stdio_read)

// C++ allocation: every replaceable operator new/delete (size_t is unsigned int on Arm EABI).
extern "C" [[noreturn]] void imptrack_firmware_rule_violated_heap_operator_new();
extern "C" [[noreturn]] void imptrack_firmware_rule_violated_heap_operator_delete();
void* operator new(std::size_t) { imptrack_firmware_rule_violated_heap_operator_new(); }
void* operator new[](std::size_t) { imptrack_firmware_rule_violated_heap_operator_new(); }
void* operator new(std::size_t, const std::nothrow_t&) noexcept {
  imptrack_firmware_rule_violated_heap_operator_new();
}
void* operator new[](std::size_t, const std::nothrow_t&) noexcept {
  imptrack_firmware_rule_violated_heap_operator_new();
}
void operator delete(void*) noexcept { imptrack_firmware_rule_violated_heap_operator_delete(); }
void operator delete[](void*) noexcept { imptrack_firmware_rule_violated_heap_operator_delete(); }
void operator delete(void*, std::size_t) noexcept {
  imptrack_firmware_rule_violated_heap_operator_delete();
}
void operator delete[](void*, std::size_t) noexcept {
  imptrack_firmware_rule_violated_heap_operator_delete();
}
