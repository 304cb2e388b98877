//! Configuration of the whole firmware: one plain struct with documented defaults and `validate()`.
