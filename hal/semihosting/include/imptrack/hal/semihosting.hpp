// Arm semihosting (the debugger/emulator services a `bkpt 0xAB` trap on M-profile cores): the
// PIL backend of the MCU images. Works under QEMU with -semihosting-config enable=on and on a
// board with a debug probe attached; on a board without a debugger a bkpt faults, so a board
// port replaces this backend (see firmware/targets/README.md).
//
// Freestanding: no libc, no heap; every call is a single trap.
#pragma once

#include <cstddef>
#include <cstdint>

namespace imptrack::hal::semihosting {

enum class OpenMode : std::uint32_t { kReadBinary = 1, kWriteBinary = 5 };

// Returns a host file handle, or -1.
int open(const char* path, OpenMode mode) noexcept;
void close(int handle) noexcept;
// Reads / writes exactly `len` bytes; false on a short transfer or an error.
bool read(int handle, void* buf, std::size_t len) noexcept;
bool write(int handle, const void* buf, std::size_t len) noexcept;
// Writes a NUL-terminated string to the emulator's console.
void write0(const char* s) noexcept;
// Writes an unsigned decimal number to the console.
void write_u32(std::uint32_t v) noexcept;
// Ends the emulation: status 0 -> ADP_Stopped_ApplicationExit (QEMU exits 0), otherwise a
// run-time error (QEMU exits 1).
[[noreturn]] void exit(int status) noexcept;

}  // namespace imptrack::hal::semihosting
