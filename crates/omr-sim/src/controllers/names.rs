//! The names of the built-in controllers.

/// The controllers [`super::build`] knows, the default first.
pub const CONTROLLERS: [&str; 4] = ["rbf", "rbf-paper", "pd", "ct"];
