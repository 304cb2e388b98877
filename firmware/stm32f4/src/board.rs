//! The NUCLEO-F446RE's peripherals wired to the robot: clocks, the pin map, and the firmware's
//! drivers built over the HAL's devices.
//!
//! # Pin map (STM32F446RE, NUCLEO-64 headers)
//!
//! | function                   | pin  | peripheral          | NUCLEO header |
//! |----------------------------|------|---------------------|---------------|
//! | SRF08 ring SCL             | PB8  | I2C1_SCL (AF4)      | D15           |
//! | SRF08 ring SDA             | PB9  | I2C1_SDA (AF4)      | D14           |
//! | left H-bridge PWM (PWMA)   | PA8  | TIM1_CH1 (AF1)      | D7            |
//! | right H-bridge PWM (PWMB)  | PA9  | TIM1_CH2 (AF1)      | D8            |
//! | left IN1 / IN2 (AIN1/AIN2) | PA0 / PA1 | GPIO out       | A0 / A1       |
//! | right IN1 / IN2 (BIN1/BIN2)| PA4 / PB0 | GPIO out       | A2 / A3       |
//! | H-bridge standby (STBY)    | PC1  | GPIO out            | A4            |
//! | left encoder A / B         | PA6 / PA7 | TIM3_CH1 / CH2 (AF2), encoder mode | D12 / D11 |
//! | right encoder A / B        | PB6 / PB7 | TIM4_CH1 / CH2 (AF2), encoder mode | D10 / CN7-21 |
//! | status LED (LD2)           | PA5  | GPIO out            | D13 (on board) |
//! | start / stop button (B1)   | PC13 | GPIO in, low = pressed | on board    |
//!
//! Also used: SysTick (the 100 Hz tick, [`crate::tick`]), the independent watchdog, the DWT
//! cycle counter (the cycle's time in the reports) and SWD (PA13/PA14) for `probe-rs`.
//! TIM1 runs at the 180 MHz APB2 timer clock, I2C1 on the 45 MHz APB1.
//!
//! # Safe states
//!
//! At reset (power-on, the reset button, the watchdog) every pin is a floating input, so the
//! H-bridge's STBY needs a pull-down resistor (10 kΩ to GND) to keep both channels off until
//! the firmware drives it. [`Board::take`] builds the H-bridges in their safe state (coast,
//! duty 0) with STBY still low; [`Standby::enable`] drives it high once the run is ready
//! ([`crate::run::Mission::start`]), [`Standby::disable`] drops it again.

use core::fmt;

use firmware::config::MAX_SONARS;
use firmware::control::{MotorDrive, Odometry, OdometryError};
use firmware::drivers::motor::{DiffDriveMotors, HBridge, MotorErrorKind};
use firmware::drivers::sonar::{SonarConfig, SonarErrorKind, SonarRing};
use stm32f4xx_hal::gpio::{AnyPin, Input, Output, PushPull};
use stm32f4xx_hal::i2c::{self, I2c};
use stm32f4xx_hal::pac::{self, I2C1, TIM1};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::qei::Qei;
use stm32f4xx_hal::rcc;
use stm32f4xx_hal::timer::PwmChannel;
use stm32f4xx_hal::watchdog::IndependentWatchdog;

use crate::encoder::QuadratureTimer;
use crate::robot;
use crate::tick::BoardOdometry;

/// Core clock, Hz: the STM32F446's top speed (the budgets assume a 168 MHz Cortex-M4F).
pub const SYSCLK_HZ: u32 = 180_000_000;

/// Watchdog timeout, milliseconds: far above the worst control cycle (the QEMU board's
/// 8.9 M instructions, ≈ 75 ms at 180 MHz with a 1.5 cycles-per-instruction margin), so only a
/// hang (a wedged I2C bus: the HAL's blocking transfers have no timeout) or a panic lets it
/// expire, and the reset puts every pin, and so both motors, off.
pub const WATCHDOG_MS: u32 = 500;

/// The SRF08 ring on I2C1.
pub type Ring = SonarRing<I2c<I2C1>, MAX_SONARS>;

/// A direction pin of an H-bridge.
pub type DirectionPin = AnyPin<Output<PushPull>>;

/// One H-bridge channel: a TIM1 PWM channel and its IN1/IN2 pins.
pub type Bridge<const C: u8> = HBridge<PwmChannel<TIM1, C>, DirectionPin, DirectionPin>;

/// Both wheels as the control loop's `Drive`: left on TIM1_CH1, right on TIM1_CH2.
pub type BoardDrive = MotorDrive<Bridge<0>, Bridge<1>>;

/// Why the board could not start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoardError {
    /// The core or device peripherals were taken before.
    Peripherals,
    /// An H-bridge refused its safe state.
    Motor(MotorErrorKind),
    /// No SRF08 answered on the bus (or the ring's configuration was refused).
    Sonar(SonarErrorKind),
    /// The odometry refused the wheel geometry of `robot.rs`.
    Odometry(OdometryError),
}

impl fmt::Display for BoardError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Peripherals => f.write_str("the peripherals were already taken"),
            Self::Motor(e) => write!(f, "H-bridge on TIM1: {e}"),
            Self::Sonar(e) => write!(f, "sonar ring on I2C1 (PB8 SCL, PB9 SDA): {e}"),
            Self::Odometry(e) => write!(f, "robot.rs: {e}"),
        }
    }
}

impl core::error::Error for BoardError {}

/// The H-bridges' STBY line: low, both channels are off whatever their inputs say.
pub struct Standby(AnyPin<Output<PushPull>>);

impl Standby {
    /// STBY high: the channels follow their PWM and direction inputs.
    pub fn enable(&mut self) {
        self.0.set_high();
    }

    /// STBY low: both channels off.
    pub fn disable(&mut self) {
        self.0.set_low();
    }
}

/// Everything the robot's run needs, built and in its safe state.
pub struct Board {
    /// The SRF08 ring, configured (gain, range), nothing firing.
    pub ring: Ring,
    /// The two H-bridges in coast at duty 0.
    pub drive: BoardDrive,
    /// Their STBY line, still low.
    pub standby: Standby,
    /// The odometry over both encoders, at [`robot::START`]; handed to the tick.
    pub odometry: BoardOdometry,
    /// SysTick, for the tick.
    pub syst: pac::SYST,
    /// The independent watchdog, running.
    pub watchdog: IndependentWatchdog,
    /// LD2.
    pub led: AnyPin<Output<PushPull>>,
    /// B1 (low while pressed).
    pub button: AnyPin<Input>,
    /// The last reset was the watchdog's.
    pub watchdog_reset: bool,
}

impl Board {
    /// Takes the peripherals, starts the watchdog, sets the clocks (HSI → PLL → 180 MHz) and
    /// builds the drivers: the H-bridges on TIM1 and their pins in their safe state (STBY low,
    /// coast, duty 0), the SRF08 ring on I2C1, the encoders on TIM3/TIM4 and the odometry
    /// over them.
    ///
    /// # Errors
    /// [`BoardError`] naming what did not start; the H-bridges stay in standby then.
    pub fn take() -> Result<Self, BoardError> {
        let (Some(dp), Some(mut cp)) = (pac::Peripherals::take(), pac::CorePeripherals::take())
        else {
            return Err(BoardError::Peripherals);
        };
        // Before anything else: a hang from here on resets the chip with the motors off.
        let watchdog_reset = dp.RCC.csr().read().wdgrstf().bit_is_set();
        dp.RCC.csr().modify(|_, w| w.rmvf().set_bit());
        let mut watchdog = IndependentWatchdog::new(dp.IWDG);
        // While the debugger halts the core, the watchdog waits too.
        watchdog.stop_on_debug(&dp.DBGMCU, true);
        watchdog.start(WATCHDOG_MS.millis());
        let mut rcc = dp.RCC.freeze(rcc::Config::hsi().sysclk(SYSCLK_HZ.Hz()));
        cp.DCB.enable_trace();
        cp.DWT.enable_cycle_counter();

        let gpioa = dp.GPIOA.split(&mut rcc);
        let gpiob = dp.GPIOB.split(&mut rcc);
        let gpioc = dp.GPIOC.split(&mut rcc);
        let mut standby = Standby(gpioc.pc1.into_push_pull_output().erase());
        standby.disable();

        let (_, (pwm_left, pwm_right, ..)) = dp.TIM1.pwm_hz(robot::PWM_HZ.Hz(), &mut rcc);
        let mut pwm_left = pwm_left.with(gpioa.pa8);
        let mut pwm_right = pwm_right.with(gpioa.pa9);
        pwm_left.enable();
        pwm_right.enable();
        let left = HBridge::new(
            pwm_left,
            low(gpioa.pa0.into_push_pull_output().erase()),
            low(gpioa.pa1.into_push_pull_output().erase()),
        )
        .map_err(|e| BoardError::Motor(e.into()))?;
        let right = HBridge::new(
            pwm_right,
            low(gpioa.pa4.into_push_pull_output().erase()),
            low(gpiob.pb0.into_push_pull_output().erase()),
        )
        .map_err(|e| BoardError::Motor(e.into()))?;
        let drive =
            MotorDrive::new(DiffDriveMotors::new(left, right), robot::CONFIG.max_wheel_speed_mps);

        let bus =
            dp.I2C1.i2c((gpiob.pb8, gpiob.pb9), i2c::Mode::standard(robot::I2C_HZ.Hz()), &mut rcc);
        let ring_cfg = SonarConfig {
            max_range_m: robot::CONFIG.sonar_range_m,
            groups: robot::CONFIG.sonar_groups,
            ..SonarConfig::default()
        };
        let ring = Ring::new(bus, ring_cfg).map_err(|e| BoardError::Sonar(e.into()))?;

        let left = Qei::new(dp.TIM3, (gpioa.pa6, gpioa.pa7), &mut rcc);
        let right = Qei::new(dp.TIM4, (gpiob.pb6, gpiob.pb7), &mut rcc);
        let odometry = Odometry::new(
            QuadratureTimer::new(left, robot::LEFT_ENCODER_REVERSED),
            QuadratureTimer::new(right, robot::RIGHT_ENCODER_REVERSED),
            robot::ODOMETRY,
            robot::START,
        )
        .map_err(BoardError::Odometry)?;

        Ok(Self {
            ring,
            drive,
            standby,
            odometry,
            syst: cp.SYST,
            watchdog,
            led: gpioa.pa5.into_push_pull_output().erase(),
            button: gpioc.pc13.into_floating_input().erase(),
            watchdog_reset,
        })
    }
}

/// An output pin, driven low.
fn low(mut pin: DirectionPin) -> DirectionPin {
    pin.set_low();
    pin
}
