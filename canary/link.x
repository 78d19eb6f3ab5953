/* A Cortex-M4F with 1 MiB of flash and 256 KiB of RAM (an STM32F4-class part). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 256K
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
