//! Storage for the run's large objects in statics instead of on the stack.
//!
//! A [`StaticCell`] (in `.bss`) is filled at run time, so its value is built on the stack
//! first; a [`ConstCell`] holds a value built at compile time by a `const fn` (the firmware's
//! `ControlLoop::empty`), with no stack copy, in `.data`. `cargo xtask size` counts both as
//! static RAM. The simulator's world and devices are not the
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

/// A static slot holding a value built at compile time by a `const fn`, lent out once: no
/// stack temporary at run time, however large the value. It is in `.data` (its image in
/// flash too) unless every byte of the value is zero.
pub struct ConstCell<T> {
    taken: AtomicBool,
    value: UnsafeCell<T>,
}

// SAFETY: the value is reachable only through the one `&'static mut` that `take` hands out,
// once (guarded by `taken`), so no two threads or handlers can share it.
unsafe impl<T> Sync for ConstCell<T> {}

impl<T> ConstCell<T> {
    /// A cell holding `value` (evaluated at compile time in a `static` initialiser).
    pub const fn new(value: T) -> Self {
        Self { taken: AtomicBool::new(false), value: UnsafeCell::new(value) }
    }

    /// Lends the value out for the rest of the run; `None` if it was taken before.
    // The `&mut` is unique although `self` is shared: `taken` lets only the first call make it.
    #[allow(clippy::mut_from_ref)]
    pub fn take(&'static self) -> Option<&'static mut T> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: `taken` was false, so this is the only reference ever made to the value.
        Some(unsafe { &mut *self.value.get() })
    }
}
