/* Cortex-M0+ image. Regions sized like a small M0+ part; the addresses fit QEMU's mps2-an385
   (code memory at 0x00000000, SRAM at 0x20000000) and the microbit (nRF51: flash at
   0x00000000, 16 KiB SRAM at 0x20000000). A board port changes ORIGIN/LENGTH only. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 64K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 16K
}
__stack_size__ = 1024;
INCLUDE sections.ld
