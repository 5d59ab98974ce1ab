/* Cortex-M4F image. Regions sized like a small M4F part; the addresses are those of QEMU's
   mps2-an386 (code memory at 0x00000000, SRAM at 0x20000000), where the PIL image runs.
   A board port changes ORIGIN/LENGTH only. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 64K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 16K
}
__stack_size__ = 1024;
INCLUDE sections.ld
