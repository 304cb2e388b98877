//! The closed loop: the firmware's ControlLoop driving the simulated robot through its devices.
