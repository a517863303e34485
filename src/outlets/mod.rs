//! Where frames go. Every outlet runs on its own thread behind a bounded [`FrameLink`]
//! (`engine::frame`): the physics thread never waits for it. The [`Outlet`] trait is what a
//! transport implements; [`spawn`] runs one; CSV ([`csv::CsvOutlet`]) is the first.
//!
//! [`FrameLink`]: crate::engine::frame::link

pub mod csv;

use std::thread::JoinHandle;
use std::time::Duration;

use thiserror::Error;

use crate::engine::frame::{Frame, FrameReceiver, Received};

/// What every outlet knows about the run before the first frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Whisker names, in frame order.
    pub whiskers: Vec<String>,
    /// Physics rate [Hz].
    pub physics_rate_hz: u32,
    /// Publish rate [Hz].
    pub publish_rate_hz: u32,
    /// The scenario as TOML (what the run was configured with).
    pub config_toml: String,
}

/// An outlet failure (the run goes on; the outlet stops and the failure is reported).
#[derive(Debug, Error)]
pub enum OutletError {
    /// I/O on the outlet's file or socket.
    #[error("{outlet}: {context}: {cause}")]
    Io {
        /// Outlet name.
        outlet: String,
        /// What it was doing.
        context: String,
        /// Cause (in the message, not a separate source: printed once).
        cause: std::io::Error,
    },
    /// Anything else.
    #[error("{outlet}: {message}")]
    Other {
        /// Outlet name.
        outlet: String,
        /// What went wrong.
        message: String,
    },
}

/// A consumer of published frames, run on its own thread.
pub trait Outlet: Send {
    /// A short name for logs (`csv`, `iceoryx2`, …).
    fn name(&self) -> &str;
    /// Where it publishes or records, for the start-up message.
    fn describe(&self) -> String;
    /// Handles one frame (with the commands applied since the previous one).
    fn frame(&mut self, frame: &Frame) -> Result<(), OutletError>;
    /// Called when no frame came for a while (paused, lockstep, a slow scene): a chance to
    /// flush buffers.
    fn idle(&mut self) -> Result<(), OutletError> {
        Ok(())
    }
    /// Finishes: flushes and closes (called once, after the last frame).
    fn finish(&mut self) -> Result<(), OutletError>;
}

/// What an outlet thread did.
#[derive(Debug)]
pub struct OutletReport {
    /// Outlet name.
    pub name: String,
    /// Frames handled.
    pub frames: u64,
    /// The failure that stopped it, if any.
    pub error: Option<OutletError>,
}

/// Runs `outlet` on a new thread until the link closes (the engine stopped), then drains the
/// remaining frames and finishes the outlet. An outlet that fails ignores the frames that
/// follow and reports the failure when joined.
pub fn spawn(
    mut outlet: Box<dyn Outlet>,
    mut rx: FrameReceiver,
) -> std::io::Result<JoinHandle<OutletReport>> {
    let name = outlet.name().to_string();
    std::thread::Builder::new()
        .name(format!("outlet-{name}"))
        .spawn(move || {
            let mut frames = 0u64;
            let mut error = None;
            loop {
                match rx.recv(Duration::from_millis(20)) {
                    Received::Frame(f) => {
                        if error.is_none() {
                            match outlet.frame(&f) {
                                Ok(()) => frames += 1,
                                Err(e) => {
                                    tracing::error!("{e}; this outlet stops");
                                    error = Some(e);
                                }
                            }
                        }
                        rx.recycle(f);
                    }
                    Received::Idle => {
                        if error.is_none() {
                            if let Err(e) = outlet.idle() {
                                tracing::error!("{e}; this outlet stops");
                                error = Some(e);
                            }
                        }
                    }
                    Received::Closed => break,
                }
            }
            if error.is_none() {
                if let Err(e) = outlet.finish() {
                    error = Some(e);
                }
            }
            OutletReport {
                name,
                frames,
                error,
            }
        })
}
