/* The STM32F405 (a Cortex-M4F; the Netduino Plus 2 board that .ci/cortex-m.sh emulates):
   1 MiB of flash, and 128 KiB of SRAM (SRAM1 and SRAM2, contiguous). Its other 64 KiB of
   RAM, the core-coupled memory at 0x10000000, is not used: the stack is one region. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

SECTIONS
{
  /* Initial stack pointer (top of RAM), then the reset vector. Nothing else is used: the
     canary takes no interrupts. */
  .vector_table ORIGIN(FLASH) :
  {
    LONG(ORIGIN(RAM) + LENGTH(RAM));
    KEEP(*(.vector_table.reset_vector));
  } > FLASH

  .text : { *(.text .text.*) } > FLASH
  .rodata : ALIGN(4) { *(.rodata .rodata.*) } > FLASH
  .data : ALIGN(4) { *(.data .data.*) } > RAM AT > FLASH
  .bss (NOLOAD) : ALIGN(4) { *(.bss .bss.*) *(COMMON) } > RAM

  /DISCARD/ : { *(.ARM.exidx .ARM.exidx.* .ARM.extab.*) }
}

/* The reset handler runs straight from the vector table, with no start-up code to copy
   .data or zero .bss: the program must have neither (all its state is on the stack). */
ASSERT(SIZEOF(.data) == 0, "the canary must not need .data initialisation");
ASSERT(SIZEOF(.bss) == 0, "the canary must not need .bss zeroing");
