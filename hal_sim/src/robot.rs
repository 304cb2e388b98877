//! Differential-drive robot kinematics integrated at a fixed simulation step.
