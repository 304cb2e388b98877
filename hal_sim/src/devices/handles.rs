//! The device handles the firmware's drivers hold: each a reference to the shared
//! [`SimCore`] behind one embedded-hal 1.0 trait (I2C, PWM, pins, clock, encoder, delay),
//! and [`Devices`], the whole set for a robot.
//!
//! Where it sits: part of [`crate::devices`]; the behaviour they reach is the core's.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::cell::RefCell;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, OutputPin, StatefulOutputPin};
use embedded_hal::i2c::{self, I2c, NoAcknowledgeSource, Operation, SevenBitAddress};
use embedded_hal::pwm::{self, SetDutyCycle};
use firmware::drivers::encoder::{self, Encoder};

use super::{BridgePin, ENCODER_TICKS_PER_M, MAX_DUTY, Side, SimCore};

/// The simulated I2C bus carrying the SRF08-compatible rangers (see the module docs).
#[derive(Debug)]
pub struct SimI2c<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
}

impl<'a, 'w, 'm> SimI2c<'a, 'w, 'm> {
    /// The bus of the robot in `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self { core }
    }
}

impl i2c::ErrorType for SimI2c<'_, '_, '_> {
    type Error = i2c::ErrorKind;
}

impl I2c<SevenBitAddress> for SimI2c<'_, '_, '_> {
    fn transaction(
        &mut self,
        address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        let mut core = self.core.try_borrow_mut().map_err(|_| i2c::ErrorKind::Other)?;
        let index = core
            .ranger_index(address)
            .ok_or(i2c::ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address))?;
        for op in operations {
            match op {
                Operation::Write(bytes) => core.i2c_write(index, bytes),
                Operation::Read(buf) => core.i2c_read(index, buf)?,
            }
        }
        Ok(())
    }
}

/// One H-bridge channel's PWM input (duty 0..=[`MAX_DUTY`]).
#[derive(Debug)]
pub struct SimPwm<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    side: Side,
}

impl<'a, 'w, 'm> SimPwm<'a, 'w, 'm> {
    /// The PWM input of the `side` channel.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>, side: Side) -> Self {
        Self { core, side }
    }

    /// The left channel's PWM input.
    pub fn left(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self::new(core, Side::Left)
    }

    /// The right channel's PWM input.
    pub fn right(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self::new(core, Side::Right)
    }
}

impl pwm::ErrorType for SimPwm<'_, '_, '_> {
    type Error = pwm::ErrorKind;
}

impl SetDutyCycle for SimPwm<'_, '_, '_> {
    fn max_duty_cycle(&self) -> u16 {
        MAX_DUTY
    }

    /// Sets the duty; above [`MAX_DUTY`] is refused with `ErrorKind::Other`.
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        if duty > MAX_DUTY {
            return Err(pwm::ErrorKind::Other);
        }
        let mut core = self.core.try_borrow_mut().map_err(|_| pwm::ErrorKind::Other)?;
        if let Some(ch) = core.motors.get_mut(self.side as usize) {
            ch.duty = duty;
        }
        Ok(())
    }
}

/// One H-bridge direction input (IN1 or IN2 of a channel).
#[derive(Debug)]
pub struct SimPin<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    side: Side,
    pin: BridgePin,
}

impl<'a, 'w, 'm> SimPin<'a, 'w, 'm> {
    /// Input `pin` of the `side` channel.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>, side: Side, pin: BridgePin) -> Self {
        Self { core, side, pin }
    }

    fn set(&mut self, high: bool) -> Result<(), digital::ErrorKind> {
        let mut core = self.core.try_borrow_mut().map_err(|_| digital::ErrorKind::Other)?;
        if let Some(ch) = core.motors.get_mut(self.side as usize) {
            match self.pin {
                BridgePin::In1 => ch.in1 = high,
                BridgePin::In2 => ch.in2 = high,
            }
        }
        Ok(())
    }

    fn get(&self) -> Result<bool, digital::ErrorKind> {
        let core = self.core.try_borrow().map_err(|_| digital::ErrorKind::Other)?;
        let ch = core.motor(self.side);
        Ok(match self.pin {
            BridgePin::In1 => ch.in1,
            BridgePin::In2 => ch.in2,
        })
    }
}

impl digital::ErrorType for SimPin<'_, '_, '_> {
    type Error = digital::ErrorKind;
}

impl OutputPin for SimPin<'_, '_, '_> {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.set(false)
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.set(true)
    }
}

impl StatefulOutputPin for SimPin<'_, '_, '_> {
    fn is_set_high(&mut self) -> Result<bool, Self::Error> {
        self.get()
    }

    fn is_set_low(&mut self) -> Result<bool, Self::Error> {
        self.get().map(|h| !h)
    }
}

/// The simulated monotonic clock.
#[derive(Debug, Clone, Copy)]
pub struct SimClock<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
}

impl<'a, 'w, 'm> SimClock<'a, 'w, 'm> {
    /// The clock of `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self { core }
    }

    /// Simulated time since start, µs (0 if the core is mutably borrowed elsewhere).
    pub fn now_us(&self) -> u64 {
        self.core.try_borrow().map(|c| c.time_us()).unwrap_or(0)
    }
}

impl crate::faults::Clock for SimClock<'_, '_, '_> {
    fn now_us(&self) -> u64 {
        SimClock::now_us(self)
    }
}

/// One wheel's quadrature encoder: a 16-bit counter of [`ENCODER_TICKS_PER_M`] ticks per
/// metre the wheel turned (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct SimEncoder<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    side: Side,
}

impl<'a, 'w, 'm> SimEncoder<'a, 'w, 'm> {
    /// The encoder of the `side` wheel.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>, side: Side) -> Self {
        Self { core, side }
    }
}

impl encoder::ErrorType for SimEncoder<'_, '_, '_> {
    type Error = encoder::ErrorKind;
}

impl Encoder for SimEncoder<'_, '_, '_> {
    /// The counter; `ErrorKind::Other` if the core is borrowed elsewhere.
    fn count(&mut self) -> Result<u16, Self::Error> {
        let core = self.core.try_borrow().map_err(|_| encoder::ErrorKind::Other)?;
        let ticks = libm::floor(core.turned_m(self.side) * f64::from(ENCODER_TICKS_PER_M));
        // The counter keeps the low 16 bits of the whole count.
        let wrapped = if ticks.is_finite() { (ticks % 65_536.0) as i64 } else { 0 };
        Ok(wrapped as u16)
    }
}

/// A `DelayNs` that moves simulated time on (the robot keeps moving meanwhile).
#[derive(Debug)]
pub struct SimDelay<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
}

impl<'a, 'w, 'm> SimDelay<'a, 'w, 'm> {
    /// The delay of `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self { core }
    }
}

impl DelayNs for SimDelay<'_, '_, '_> {
    fn delay_ns(&mut self, ns: u32) {
        if let Ok(mut c) = self.core.try_borrow_mut() {
            c.advance_ns(u64::from(ns));
        }
    }

    fn delay_us(&mut self, us: u32) {
        if let Ok(mut c) = self.core.try_borrow_mut() {
            c.advance(u64::from(us));
        }
    }

    fn delay_ms(&mut self, ms: u32) {
        if let Ok(mut c) = self.core.try_borrow_mut() {
            c.advance(u64::from(ms) * 1000);
        }
    }
}

/// Every device of the simulated robot, all sharing one [`SimCore`].
#[derive(Debug)]
pub struct Devices<'a, 'w, 'm> {
    /// The sonar ring's I2C bus.
    pub i2c: SimI2c<'a, 'w, 'm>,
    /// Left channel PWM.
    pub left_pwm: SimPwm<'a, 'w, 'm>,
    /// Left channel IN1.
    pub left_in1: SimPin<'a, 'w, 'm>,
    /// Left channel IN2.
    pub left_in2: SimPin<'a, 'w, 'm>,
    /// Right channel PWM.
    pub right_pwm: SimPwm<'a, 'w, 'm>,
    /// Right channel IN1.
    pub right_in1: SimPin<'a, 'w, 'm>,
    /// Right channel IN2.
    pub right_in2: SimPin<'a, 'w, 'm>,
    /// Left wheel encoder.
    pub left_encoder: SimEncoder<'a, 'w, 'm>,
    /// Right wheel encoder.
    pub right_encoder: SimEncoder<'a, 'w, 'm>,
    /// The clock.
    pub clock: SimClock<'a, 'w, 'm>,
    /// The delay.
    pub delay: SimDelay<'a, 'w, 'm>,
}

impl<'a, 'w, 'm> Devices<'a, 'w, 'm> {
    /// All devices of the robot in `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        Self {
            i2c: SimI2c::new(core),
            left_pwm: SimPwm::left(core),
            left_in1: SimPin::new(core, Side::Left, BridgePin::In1),
            left_in2: SimPin::new(core, Side::Left, BridgePin::In2),
            right_pwm: SimPwm::right(core),
            right_in1: SimPin::new(core, Side::Right, BridgePin::In1),
            right_in2: SimPin::new(core, Side::Right, BridgePin::In2),
            left_encoder: SimEncoder::new(core, Side::Left),
            right_encoder: SimEncoder::new(core, Side::Right),
            clock: SimClock::new(core),
            delay: SimDelay::new(core),
        }
    }
}
