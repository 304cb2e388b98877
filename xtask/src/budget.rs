//! The budgets the board binary is held to: one place for every number.
//!
//! The control loop runs at [`LOOP_RATE_HZ`] on a [`CORE_CLOCK_HZ`] Cortex-M4F. QEMU counts
//! instructions, not cycles; most Cortex-M4 instructions take one cycle, FPU loads/stores,
//! divides and branches more, so the cycle budget is divided by [`CPI_MARGIN`].

/// Control-loop rate, Hz.
pub const LOOP_RATE_HZ: u64 = 10;
/// Core clock of the target board (STM32F4-class Cortex-M4F), Hz.
pub const CORE_CLOCK_HZ: u64 = 168_000_000;
/// Cycles-per-instruction margin: each counted instruction may cost this many cycles.
pub const CPI_MARGIN: f64 = 1.5;

/// Hard limit on instructions in one control cycle: 168e6 / 10 / 1.5 = 11.2 M. Over it fails.
pub const CYCLE_INSTRUCTIONS_HARD: u64 =
    (CORE_CLOCK_HZ as f64 / LOOP_RATE_HZ as f64 / CPI_MARGIN) as u64;
/// Target for the worst control cycle (≈ 18 ms at 168 MHz with the margin): reported.
pub const CYCLE_INSTRUCTIONS_TARGET: u64 = 2_000_000;

/// Target for a plan's set-up (the `setup` phase) in its worst cycle: reported.
pub const SETUP_INSTRUCTIONS_TARGET: u64 = 500_000;
/// Target for sensing (the `sense` phase, which runs in every cycle), on average: reported.
pub const SENSE_MEAN_INSTRUCTIONS_TARGET: u64 = 100_000;

/// Hard limit on static RAM (.data + .bss) plus the stack high-water mark, bytes.
pub const RAM_HARD_BYTES: u64 = 64 * 1024;
/// Target for static RAM plus stack, bytes: reported.
pub const RAM_TARGET_BYTES: u64 = 48 * 1024;
/// Hard limit on flash (.vector_table + .text + .rodata + the .data image), bytes.
pub const FLASH_HARD_BYTES: u64 = 128 * 1024;
/// Target for flash, bytes: reported.
pub const FLASH_TARGET_BYTES: u64 = 96 * 1024;

/// Guest instructions per SysTick tick under `-icount shift=0` on mps2-an386 (1 ns per
/// instruction, SysTick at 25 MHz); the board binary measures it on every run.
pub const INSTRUCTIONS_PER_TICK: f64 = 40.0;
/// How far the measured factor may stray from [`INSTRUCTIONS_PER_TICK`] (relative).
pub const INSTRUCTIONS_PER_TICK_TOLERANCE: f64 = 0.005;

/// Wall-clock limit for one QEMU run, seconds (a hung run fails instead of blocking CI).
pub const QEMU_TIMEOUT_S: u32 = 300;

// Every target is inside its hard limit.
const _: () = assert!(
    CYCLE_INSTRUCTIONS_TARGET < CYCLE_INSTRUCTIONS_HARD
        && SETUP_INSTRUCTIONS_TARGET < CYCLE_INSTRUCTIONS_TARGET
        && SENSE_MEAN_INSTRUCTIONS_TARGET < CYCLE_INSTRUCTIONS_TARGET
        && RAM_TARGET_BYTES < RAM_HARD_BYTES
        && FLASH_TARGET_BYTES < FLASH_HARD_BYTES
);

/// `"ok"`, `"over target"` or `"OVER BUDGET"` for `value` against a target and a hard limit.
pub fn verdict(value: u64, target: u64, hard: u64) -> &'static str {
    if value > hard {
        "OVER BUDGET"
    } else if value > target {
        "over target"
    } else {
        "ok"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycle_budget_is_11_2_million_instructions() {
        assert_eq!(CYCLE_INSTRUCTIONS_HARD, 11_200_000);
    }

    #[test]
    fn verdict_separates_target_and_hard_limit() {
        assert_eq!(verdict(10, 20, 30), "ok");
        assert_eq!(verdict(20, 20, 30), "ok");
        assert_eq!(verdict(25, 20, 30), "over target");
        assert_eq!(verdict(31, 20, 30), "OVER BUDGET");
    }
}
