//! A wheel encoder on a 16-bit timer in encoder mode, as the firmware's [`Encoder`].
//!
//! The HAL's [`Qei`] puts TIM3 or TIM4 in encoder mode 3 (both edges of both channels: four
//! counts per encoder line) counting up to 0xFFFF and wrapping: the register the firmware's
//! [`Encoder`] trait describes. [`QuadratureTimer`] reads it, mirrored for a wheel mounted the
//! other way round, and [`firmware::control::Odometry`] turns the wrapping differences into
//! the pose. A timer register read cannot fail, so [`Encoder::count`] always returns `Ok`.

use firmware::drivers::encoder::{Encoder, ErrorKind, ErrorType};
use stm32f4xx_hal::hal_02::Qei as _;
use stm32f4xx_hal::qei::{Instance, Qei};

/// One wheel's quadrature counter: a timer in encoder mode, owned.
pub struct QuadratureTimer<TIM: Instance> {
    qei: Qei<TIM>,
    reversed: bool,
}

impl<TIM: Instance> QuadratureTimer<TIM> {
    /// Wraps a timer the HAL set up in encoder mode; `reversed` mirrors the count, for a wheel
    /// whose counter falls as the robot drives forward.
    pub fn new(qei: Qei<TIM>, reversed: bool) -> Self {
        Self { qei, reversed }
    }
}

impl<TIM: Instance> ErrorType for QuadratureTimer<TIM> {
    type Error = ErrorKind;
}

impl<TIM> Encoder for QuadratureTimer<TIM>
where
    TIM: Instance<Width = u16>,
{
    fn count(&mut self) -> Result<u16, ErrorKind> {
        let raw = self.qei.count();
        // Mirroring a wrapping counter: 0 − raw, so a step of +1 reads as −1.
        Ok(if self.reversed { 0u16.wrapping_sub(raw) } else { raw })
    }
}
