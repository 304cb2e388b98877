//! The fixed-rate sense-plan-act control loop.
