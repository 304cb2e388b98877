//! The simulated world: outer bounds, rectangles, polygons and occupancy maps; ray casts, clearance and collision queries.
