//! The stack's high-water mark on the chip, from `cortex-m-rt`'s `paint-stack`.
//!
//! At reset `cortex-m-rt` fills the stack region, from `_stack_end` (just above the statics)
//! to `_stack_start` (the top of RAM, where the stack grows down from), with
//! [`STACK_PAINT_VALUE`]. The lowest word that no longer holds it is the deepest the stack has
//! been since reset. The board prints it at the end of every attempt: the figure `cargo xtask
//! size` cannot measure without running the robot (it reports the QEMU board's for the same
//! loop instead), read here on the real thing.
//!
//! This is the one place the board reads memory it does not own, hence its `unsafe`.

use cortex_m_rt::STACK_PAINT_VALUE;

#[allow(unsafe_code)]
unsafe extern "C" {
    /// Top of the stack (highest address + 1), from `link.x`.
    static _stack_start: u32;
    /// Lowest address the stack may reach, from `link.x`.
    static _stack_end: u32;
}

/// How much of the stack region has been used since reset.
#[derive(Clone, Copy, Debug)]
pub struct StackUsage {
    /// Bytes from the top of the stack down to the deepest overwritten word.
    pub used_bytes: usize,
    /// Bytes in the stack region (RAM above the statics).
    pub size_bytes: usize,
}

/// Scans the painted region from the bottom up for the first overwritten word.
#[allow(unsafe_code)]
pub fn high_water() -> StackUsage {
    let bottom = (&raw const _stack_end) as usize;
    let top = (&raw const _stack_start) as usize;
    let mut addr = bottom;
    while addr < top {
        // SAFETY: `bottom..top` is the RAM region `link.x` reserves for the stack, word aligned
        // (`link.x` asserts both ends); a volatile read of it has no side effects, and a word
        // the running stack holds is only read, never written.
        let word = unsafe { core::ptr::read_volatile(addr as *const u32) };
        if word != STACK_PAINT_VALUE {
            break;
        }
        addr += 4;
    }
    StackUsage { used_bytes: top - addr, size_bytes: top - bottom }
}
