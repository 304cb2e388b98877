//! The board's time base: SysTick at [`TICK_HZ`], the clock of the control loop and the
//! odometry's integration.
//!
//! Every tick (10 ms) the SysTick handler counts the tick and integrates the odometry over the
//! two wheel encoders ([`Odometry::update`]), as the simulator does between control periods
//! (`hal_sim::sim::ODOMETRY_PERIOD_US`), so the pose follows the path even while a control
//! cycle is busy solving. The main loop sleeps (`wfi`) between ticks and calls the control
//! loop's step every [`TICKS_PER_STEP`] ticks with [`now_us`].
//!
//! The odometry is shared between the handler and the main loop through a
//! `critical_section::Mutex` (interrupts masked for the few microseconds of an update or a
//! read); the tick count is an atomic. No `unsafe` here.

use core::cell::RefCell;
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use critical_section::Mutex;
use firmware::control::{Odometry, PoseSource};
use firmware::geometry::Pose;
use stm32f4xx_hal::pac::{TIM3, TIM4};

use crate::encoder::QuadratureTimer;

/// Ticks per second: the odometry's rate.
pub const TICK_HZ: u32 = 100;
/// Microseconds per tick.
pub const TICK_US: u64 = 1_000_000 / TICK_HZ as u64;

/// The odometry over the two wheel encoders (left on TIM3, right on TIM4).
pub type BoardOdometry = Odometry<QuadratureTimer<TIM3>, QuadratureTimer<TIM4>>;

/// Ticks since [`start`], wrapping after 2³² (497 days at 100 Hz; the control loop
/// re-anchors its schedule when time goes backwards).
static TICKS: AtomicU32 = AtomicU32::new(0);

/// The odometry, once [`start`] has handed it over.
static ODOMETRY: Mutex<RefCell<Option<BoardOdometry>>> = Mutex::new(RefCell::new(None));

/// Hands `odometry` to the tick handler and starts SysTick at [`TICK_HZ`] from the core
/// clock `sysclk_hz`.
pub fn start(mut syst: SYST, sysclk_hz: u32, odometry: BoardOdometry) {
    critical_section::with(|cs| ODOMETRY.borrow_ref_mut(cs).replace(odometry));
    syst.set_clock_source(SystClkSource::Core);
    // 180 MHz / 100 Hz = 1.8 M, within SysTick's 24 bits.
    syst.set_reload(sysclk_hz / TICK_HZ - 1);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

/// Ticks since [`start`] (wrapping).
pub fn ticks() -> u32 {
    TICKS.load(Ordering::Relaxed)
}

/// The time of tick `tick`, microseconds since [`start`].
pub fn tick_us(tick: u32) -> u64 {
    u64::from(tick) * TICK_US
}

/// Puts the pose at `pose` and takes the counters as they are as the new baseline: the robot
/// was carried back to the start.
pub fn reset_pose(pose: Pose) {
    critical_section::with(|cs| {
        if let Some(odometry) = ODOMETRY.borrow_ref_mut(cs).as_mut() {
            odometry.reset(pose);
        }
    });
}

/// Counter reads that failed (none can on a timer; kept for the report).
pub fn read_faults() -> u32 {
    critical_section::with(|cs| ODOMETRY.borrow_ref(cs).as_ref().map_or(0, Odometry::read_faults))
}

/// The shared odometry as the control loop's [`PoseSource`]: brought up to date and read in
/// one critical section.
#[derive(Debug, Default)]
pub struct SharedPose {
    /// The last pose read, for the (impossible) case of no odometry.
    last: Option<Pose>,
}

impl PoseSource for SharedPose {
    fn pose(&mut self) -> Pose {
        let now = critical_section::with(|cs| {
            ODOMETRY.borrow_ref_mut(cs).as_mut().map(|odometry| odometry.pose())
        });
        let pose = now.or(self.last).unwrap_or(crate::robot::START);
        self.last = Some(pose);
        pose
    }
}

/// Every 10 ms: one tick, and the odometry integrated over the encoders' counts since the last.
#[exception]
fn SysTick() {
    TICKS.fetch_add(1, Ordering::Relaxed);
    critical_section::with(|cs| {
        if let Some(odometry) = ODOMETRY.borrow_ref_mut(cs).as_mut() {
            // A failed read is counted by the odometry and caught up at the next tick.
            let _ = odometry.update();
        }
    });
}
