//! Storage for the run's large objects in statics instead of on the stack.
//!
//! The firmware's grid, solver and loop state live in `.bss` through a [`StaticCell`], where
//! `cargo xtask size` counts them as static RAM. The simulator's world and devices are not the
//! firmware's: put their cells in the `.sim` section (`#[unsafe(link_section = ".sim")]`),
//! which `memory.x` places in RAM after the firmware's statics and `cargo xtask size` reports
//! apart, outside the firmware's budget.

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, Ordering};

/// A static slot that is filled once at run time and then lent out for the rest of the run.
pub struct StaticCell<T> {
    taken: AtomicBool,
    value: UnsafeCell<MaybeUninit<T>>,
}

// SAFETY: the value is reachable only through the one `&'static mut` that `init_with` hands
// out, once (guarded by `taken`), so no two threads or handlers can share it.
unsafe impl<T> Sync for StaticCell<T> {}

impl<T> StaticCell<T> {
    /// An empty cell (zero bytes in flash: `.bss`, or NOLOAD in `.sim`).
    #[allow(clippy::new_without_default)]
    pub const fn new() -> Self {
        Self { taken: AtomicBool::new(false), value: UnsafeCell::new(MaybeUninit::uninit()) }
    }

    /// Fills the cell with `f()` and lends it out for the rest of the run; `None` if it was
    /// filled before.
    // The `&mut` is unique although `self` is shared: `taken` lets only the first call make it.
    #[allow(clippy::mut_from_ref)]
    pub fn init_with(&'static self, f: impl FnOnce() -> T) -> Option<&'static mut T> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: `taken` was false, so this is the only reference ever made to the value.
        Some(unsafe { (*self.value.get()).write(f()) })
    }
}
