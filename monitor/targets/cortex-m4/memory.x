/* ARM MPS2 AN386 (Cortex-M4 with FPU) as emulated by QEMU: 4 MiB of code SRAM at 0,
   4 MiB of data SRAM at 0x20000000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
