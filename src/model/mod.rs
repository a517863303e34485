//! The paper's physics: pure, deterministic, no I/O and no allocation per step.

pub mod array;
pub mod bessel;
pub mod contact;
pub mod drive;
pub mod dynamics;
pub mod modes;
pub mod prefetch;
pub mod quadrature;
pub mod rounding;
pub mod simulation;
pub mod statics;
pub mod trig;
pub mod whisker;
