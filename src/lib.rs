//! whisker-emu: a real-time emulator of a rat whisker used as a tactile sensor, after the model
//! of Boubenec, Shulz & Debrégeas (2012), "Whisker encoding of mechanical events during active
//! tactile exploration", Front. Behav. Neurosci. 6:74.
//!
//! - [`model`]: the paper's physics (pure, deterministic, allocation-free per step).
//! - [`config`]: scenario files (TOML); [`scenario`]: their validation into a model scene.

// Index loops mirror the equations (matrices, recurrences over orders and modes).
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod config;
pub mod engine;
pub mod model;
pub mod outlets;
pub mod scenario;
