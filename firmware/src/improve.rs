//! Path improvements over repeated attempts (§2.3, cases 1–4).
