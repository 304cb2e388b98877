//! Simulated devices behind embedded-hal 1.0: SRF08 rangers on an I2C bus, H-bridge motor channels, clock and delay.
