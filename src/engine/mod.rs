//! The fixed-step loop: every whisker advanced by dt per tick, frames assembled at the publish
//! rate.

pub mod stepper;
