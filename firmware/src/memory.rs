//! Path memory: the whole path of each attempt (Eq. 4).
