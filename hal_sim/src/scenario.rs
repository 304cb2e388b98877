//! Scenario files (TOML): parsing and validation, with errors that name the file and the field.
