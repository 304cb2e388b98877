//! Stack high-water mark from `cortex-m-rt`'s `paint-stack`.
//!
//! At reset `cortex-m-rt` fills everything between `_stack_end` (just above the statics) and
//! `_stack_start` (the top of RAM, where the stack starts and grows down) with
//! [`cortex_m_rt::STACK_PAINT_VALUE`]. After the run, the lowest word that no longer holds the
//! paint is the deepest the stack has been. [`end_of_start_up`] paints the unused part again
//! once the run's objects are built, so [`report`] gives start-up and the control cycles apart.

use core::sync::atomic::{AtomicUsize, Ordering};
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

/// High-water mark at [`end_of_start_up`], bytes (0: not called).
static START_UP_USED: AtomicUsize = AtomicUsize::new(0);

/// Stack use of a whole run and of the part after start-up.
#[derive(Clone, Copy, Debug)]
pub struct StackReport {
    /// Deepest over the whole run, bytes from the top.
    pub used_bytes: usize,
    /// Deepest after [`end_of_start_up`] (the whole run if it was not called).
    pub run_bytes: usize,
    /// Bytes in the stack region.
    pub size_bytes: usize,
}

/// Marks the end of start-up: keeps the high-water mark so far and repaints below the stack
/// pointer, so [`report`] can tell start-up (objects built by value on the stack before they
/// move to their statics) from the control cycles.
pub fn end_of_start_up() {
    START_UP_USED.store(high_water().used_bytes, Ordering::Relaxed);
    repaint_below_sp();
}

/// The high-water marks now.
pub fn report() -> StackReport {
    let now = high_water();
    StackReport {
        used_bytes: now.used_bytes.max(START_UP_USED.load(Ordering::Relaxed)),
        run_bytes: now.used_bytes,
        size_bytes: now.size_bytes,
    }
}

/// Bytes left unpainted just below the stack pointer in [`repaint_below_sp`]: room for this
/// function's own spills and an exception frame, well above either.
const REPAINT_MARGIN: usize = 256;

/// Paints the stack again from its bottom up to [`REPAINT_MARGIN`] below the current stack
/// pointer: everything deeper is unused now, so a later [`high_water`] gives the deepest
/// point reached after this call (its `used_bytes` still count from the top of the stack).
fn repaint_below_sp() {
    let bottom = (&raw const _stack_end) as usize;
    let sp = cortex_m::register::msp::read() as usize;
    let end = sp.saturating_sub(REPAINT_MARGIN) & !3;
    let mut addr = bottom;
    while addr < end {
        // SAFETY: `bottom..end` lies in the stack region below the live stack (the stack grows
        // down from `_stack_start`, and `end` is below the stack pointer with a margin), so
        // nothing live is there; an exception taken meanwhile stacks its frame within the margin
        // or above what is already painted, and that frame is dead once it returns.
        unsafe { core::ptr::write_volatile(addr as *mut u32, STACK_PAINT_VALUE) };
        addr += 4;
    }
}
