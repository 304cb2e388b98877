//! Seeded, deterministic random numbers for simulated noise and faults.
