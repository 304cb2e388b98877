//! The sonar ring model: cones sampled by rays, maximum range, noise, dropouts and ranging time.
