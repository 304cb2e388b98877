//! Sonar scans (paper Step 1) and their rasterisation into the local grid.
