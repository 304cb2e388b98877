/* QEMU mps2-an386 (Cortex-M4F): 4 MiB code RAM at 0, 4 MiB data RAM at 0x2000_0000.
   The budgets (xtask/src/budget.rs) are far smaller than these regions; `cargo xtask size`
   measures what the binary uses, and the stack high-water mark comes from the run. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

/* The simulator's world and devices (hal_sim) run on the chip only to close the loop: they
   get their own NOLOAD section after the firmware's statics, so `cargo xtask size` reports
   them apart from the firmware's RAM budget (src/static_cell.rs). The stack starts above. */
SECTIONS
{
  .sim (NOLOAD) : ALIGN(4)
  {
    *(.sim .sim.*);
    . = ALIGN(4);
  } > RAM
} INSERT AFTER .uninit;
