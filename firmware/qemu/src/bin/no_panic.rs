//! Link-time proof that the firmware's code paths contain no reachable panic.
//!
//! Built only as `cargo build --release --bin no_panic --features panic-never` (run by
//! `cargo xtask no-panic`). `panic-never`'s panic handler calls a symbol that does not exist,
//! so the link fails if any panic path is still reachable after optimisation. Every input comes
//! from a volatile read and every output goes to a volatile write, so the optimiser can neither
//! fold the calls into constants nor drop them. Logging is compiled out (`log/max_level_off`)
//! so that `core::fmt`'s own internals are not what is tested.
//!
//! Debug builds keep every overflow and bounds check, so this is meaningful in release only.
#![no_std]
#![no_main]

use core::ptr::{read_volatile, write_volatile};
use cortex_m_rt::entry;
use panic_never as _;

/// Where inputs come from and results go: the optimiser cannot know their values.
static mut INPUT: [f32; 4] = [0.0; 4];
static mut OUTPUT: [f32; 4] = [0.0; 4];

fn input(i: usize) -> f32 {
    // SAFETY: a plain volatile read of a static that only this single-threaded program uses.
    unsafe { read_volatile((&raw const INPUT).cast::<f32>().wrapping_add(i & 3)) }
}

fn output(i: usize, value: f32) {
    // SAFETY: as in `input`.
    unsafe { write_volatile((&raw mut OUTPUT).cast::<f32>().wrapping_add(i & 3), value) }
}

#[entry]
fn main() -> ! {
    loop {
        let a = firmware::Vec2::new(input(0), input(1));
        let b = firmware::Vec2::new(input(2), input(3));
        output(0, firmware::geometry::wrap_angle(input(0)));
        output(1, firmware::geometry::distance(a, b));
        output(2, firmware::geometry::angle_of(b - a));
        output(3, firmware::geometry::unit(input(2)).x);
    }
}
