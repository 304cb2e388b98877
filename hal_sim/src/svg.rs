//! Pictures of worlds and runs, like the paper's figures.
