//! Configuration of the whole firmware: one plain struct with documented defaults and `validate()`.

/// Most sonar transducers the firmware supports on one ring: the 16 addresses an SRF08-class
/// ranger can take on one I2C bus (0x70..=0x7F, 7-bit).
pub const MAX_SONARS: usize = 16;
