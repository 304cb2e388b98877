//! The robot-centred local grid: cell kinds, potentials and world↔cell transforms.
