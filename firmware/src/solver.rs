//! SOR solver for the local Laplace problem of Eq. 3.
