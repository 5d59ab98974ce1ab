// Start-up code for the Cortex-M images: vector table, reset handler (.data copy, .bss zero,
// FPU enable on cores that have one, static constructors), fault handlers.
//
// No newlib crt0 (the images link with -nostartfiles): newlib's rdimon start-up has no vector
// table and locks up under QEMU. The symbols come from the linker scripts in this folder.
#include <cstdint>

extern "C" {
extern std::uint32_t __data_load__[];
extern std::uint32_t __data_start__[];
extern std::uint32_t __data_end__[];
extern std::uint32_t __bss_start__[];
extern std::uint32_t __bss_end__[];
extern std::uint32_t __stack_top__[];
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();

int main();
[[noreturn]] void Reset_Handler();
void Default_Handler();
// The board port overrides these (weak): a fault on a real board must put the actuator into its
// safe state (null command) before anything else.
void NMI_Handler() __attribute__((weak, alias("Default_Handler")));
void HardFault_Handler() __attribute__((weak, alias("Default_Handler")));
void MemManage_Handler() __attribute__((weak, alias("Default_Handler")));
void BusFault_Handler() __attribute__((weak, alias("Default_Handler")));
void UsageFault_Handler() __attribute__((weak, alias("Default_Handler")));
void SVC_Handler() __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler() __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler() __attribute__((weak, alias("Default_Handler")));
// The target's fatal-error hook (semihosting: print and exit; board: safe state and reset).
[[noreturn]] void imptrack_target_fatal(const char* what);
}

namespace {

using Handler = void (*)();

union VectorEntry {
  Handler handler;
  std::uint32_t* stack;
};

}  // namespace

// Cortex-M exception vectors 0-15. Device interrupts (the CAN controller's RX/TX IRQs) follow
// at 16+ in a board port.
extern "C" __attribute__((section(".isr_vector"), used)) const VectorEntry g_vector_table[16] = {
    {.stack = __stack_top__},
    {.handler = Reset_Handler},
    {.handler = NMI_Handler},
    {.handler = HardFault_Handler},
    {.handler = MemManage_Handler},
    {.handler = BusFault_Handler},
    {.handler = UsageFault_Handler},
    {.handler = nullptr},
    {.handler = nullptr},
    {.handler = nullptr},
    {.handler = nullptr},
    {.handler = SVC_Handler},
    {.handler = nullptr},
    {.handler = nullptr},
    {.handler = PendSV_Handler},
    {.handler = SysTick_Handler},
};

extern "C" void Default_Handler() { imptrack_target_fatal("unexpected exception or fault"); }

extern "C" void Reset_Handler() {
#if defined(__ARM_FP)
  // CPACR: full access to CP10 and CP11 (the FPU) before any floating-point instruction.
  volatile std::uint32_t& cpacr = *reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  cpacr = cpacr | (0xFu << 20);
  asm volatile("dsb\n\tisb" ::: "memory");
#endif
  // Word loops through volatile pointers so the compiler cannot turn them into library calls.
  volatile std::uint32_t* dst = __data_start__;
  const volatile std::uint32_t* src = __data_load__;
  while (dst < __data_end__) *dst++ = *src++;
  for (volatile std::uint32_t* p = __bss_start__; p < __bss_end__; ++p) *p = 0;
  for (void (**ctor)() = __init_array_start; ctor < __init_array_end; ++ctor) (*ctor)();
  (void)main();
  imptrack_target_fatal("main returned");
}
