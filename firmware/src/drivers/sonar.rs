//! SRF08-class I2C ultrasonic ranger driver.
