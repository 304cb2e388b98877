//! Stack high-water mark from `cortex-m-rt`'s `paint-stack`.
//!
//! At reset `cortex-m-rt` fills everything between `_stack_end` (just above the statics) and
//! `_stack_start` (the top of RAM, where the stack starts and grows down) with
//! [`cortex_m_rt::STACK_PAINT_VALUE`]. After the run, the lowest word that no longer holds the
//! paint is the deepest the stack has been.

use cortex_m_rt::STACK_PAINT_VALUE;

unsafe extern "C" {
    /// Top of the stack (highest address + 1), from `link.x`.
    static _stack_start: u32;
    /// Lowest address the stack may reach, from `link.x`.
    static _stack_end: u32;
}

/// How much of the painted stack region has been used.
#[derive(Clone, Copy, Debug)]
pub struct StackUsage {
    /// Bytes from the top of the stack down to the deepest overwritten word.
    pub used_bytes: usize,
    /// Bytes in the stack region.
    pub size_bytes: usize,
}

/// Scans the painted region from the bottom up for the first overwritten word.
pub fn high_water() -> StackUsage {
    let bottom = (&raw const _stack_end) as usize;
    let top = (&raw const _stack_start) as usize;
    let mut addr = bottom;
    while addr < top {
        // SAFETY: `bottom..top` is the RAM region `link.x` reserves for the stack, word
        // aligned (`link.x` asserts both ends); reading it has no side effects.
        let word = unsafe { core::ptr::read_volatile(addr as *const u32) };
        if word != STACK_PAINT_VALUE {
            break;
        }
        addr += 4;
    }
    StackUsage { used_bytes: top - addr, size_bytes: top - bottom }
}
