/* STM32F446RE: 512 KiB flash at 0x0800_0000, 128 KiB SRAM (SRAM1 112 KiB + SRAM2 16 KiB,
   contiguous) at 0x2000_0000. The project's budgets (xtask/src/budget.rs: RAM + stack 64 KiB,
   flash 128 KiB) are far smaller than the part; `cargo xtask size` measures what the image
   uses. The stack starts at the top of RAM and grows down towards the statics. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
