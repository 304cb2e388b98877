//! End-to-end tests of ehpf across the firmware and the simulator live in `tests/tests/`;
//! this library holds the helpers they share.
