/* Sections shared by the Cortex-M images; the per-target script defines MEMORY (FLASH, RAM)
   and __stack_size__ and then INCLUDEs this file. */
ENTRY(Reset_Handler)

SECTIONS
{
  .isr_vector ORIGIN(FLASH) :
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
    . = ALIGN(4);
  } > FLASH

  /* Unwind tables: the images are built without them; kept only if a library brings some,
     so that arm-none-eabi-size shows it. */
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

  .data :
  {
    . = ALIGN(4);
    __data_start__ = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end__ = .;
  } > RAM AT > FLASH
  __data_load__ = LOADADDR(.data);

  .bss (NOLOAD) :
  {
    . = ALIGN(4);
    __bss_start__ = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(4);
    __bss_end__ = .;
  } > RAM

  /* The main stack, reserved so that arm-none-eabi-size counts it in RAM (.bss + .stack). */
  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    __stack_limit__ = .;
    . += __stack_size__;
    . = ALIGN(8);
    __stack_top__ = .;
  } > RAM

  /DISCARD/ : { *(.ARM.attributes.discard) }
}
