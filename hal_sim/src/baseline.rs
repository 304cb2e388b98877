//! Baseline planners for comparison: the classical whole-map potential fields of the paper's Figs. 11 and 14.
