//! The real-time engine: the fixed-step loop over all whiskers ([`stepper`], on the lanes of
//! a [`pool`]), clocks and pacing ([`clock`]), published frames and the bounded queues that
//! carry them to outlet threads ([`frame`]), commands ([`command`]), and the loop that ties
//! them together ([`run`]).

pub mod claims;
pub mod clock;
pub mod command;
pub mod frame;
pub mod pool;
pub mod run;
pub mod stepper;
