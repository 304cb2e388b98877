//! The machine-readable benchmark suite behind `ehpf-sim bench`.
