//! H-bridge motor driver over SetDutyCycle and direction pins.
