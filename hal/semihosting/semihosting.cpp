#include "imptrack/hal/semihosting.hpp"

namespace imptrack::hal::semihosting {
namespace {

enum : std::uint32_t {
  kSysOpen = 0x01,
  kSysClose = 0x02,
  kSysWrite0 = 0x04,
  kSysWrite = 0x05,
  kSysRead = 0x06,
  kSysExit = 0x18,
};

constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;
constexpr std::uint32_t kAdpStoppedRunTimeErrorUnknown = 0x20023;

std::uint32_t trap(std::uint32_t op, std::uint32_t arg) noexcept {
  std::uint32_t result;
  asm volatile(
      "mov r0, %1\n\t"
      "mov r1, %2\n\t"
      "bkpt 0xAB\n\t"
      "mov %0, r0"
      : "=r"(result)
      : "r"(op), "r"(arg)
      : "r0", "r1", "memory");
  return result;
}

std::uint32_t call(std::uint32_t op, const void* arg) noexcept {
  return trap(op, static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(arg)));
}

std::size_t length(const char* s) noexcept {
  std::size_t n = 0;
  while (s[n] != '\0') ++n;
  return n;
}

}  // namespace

int open(const char* path, OpenMode mode) noexcept {
  const std::uint32_t block[3] = {reinterpret_cast<std::uintptr_t>(path),
                                  static_cast<std::uint32_t>(mode),
                                  static_cast<std::uint32_t>(length(path))};
  return static_cast<int>(call(kSysOpen, block));
}

void close(int handle) noexcept {
  const std::uint32_t block[1] = {static_cast<std::uint32_t>(handle)};
  (void)call(kSysClose, block);
}

bool read(int handle, void* buf, std::size_t len) noexcept {
  const std::uint32_t block[3] = {static_cast<std::uint32_t>(handle),
                                  reinterpret_cast<std::uintptr_t>(buf),
                                  static_cast<std::uint32_t>(len)};
  return call(kSysRead, block) == 0;  // returns the number of bytes NOT read
}

bool write(int handle, const void* buf, std::size_t len) noexcept {
  const std::uint32_t block[3] = {static_cast<std::uint32_t>(handle),
                                  reinterpret_cast<std::uintptr_t>(buf),
                                  static_cast<std::uint32_t>(len)};
  return call(kSysWrite, block) == 0;  // returns the number of bytes NOT written
}

void write0(const char* s) noexcept { (void)call(kSysWrite0, s); }

void write_u32(std::uint32_t v) noexcept {
  char buf[11];
  std::size_t i = sizeof buf - 1;
  buf[i] = '\0';
  do {
    buf[--i] = static_cast<char>('0' + v % 10u);
    v /= 10u;
  } while (v != 0 && i > 0);
  write0(&buf[i]);
}

void exit(int status) noexcept {
  (void)trap(kSysExit, status == 0 ? kAdpStoppedApplicationExit : kAdpStoppedRunTimeErrorUnknown);
  for (;;) {
  }
}

}  // namespace imptrack::hal::semihosting
