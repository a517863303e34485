//! Commands, independent of the transport that carries them (iceoryx2, ROS 2, a replayed
//! recording, a test): a validated [`Command`] type, the [`CommandRequest`] a transport
//! builds, the [`Validator`] that turns one into the other, and bounded queues into the physics
//! thread ([`CommandSender`] → [`CommandInbox`]).
//!
//! Validation happens on the sender's thread: NaN, infinities, out-of-range values and unknown
//! whisker names are rejected there with a reason, and counted; a full queue (a flood) rejects
//! and counts too. What reaches the physics thread is applied at the start of the next batch of
//! ticks, at most [`MAX_PER_BATCH`] per batch, so no burst can stall the loop. Commands whose
//! validity depends on the state at that tick (a step outside lockstep) are rejected there and
//! reported in the frame's command log with the tick.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use thiserror::Error;

/// Most commands applied in one batch of ticks; the rest wait for the next batch.
pub const MAX_PER_BATCH: usize = 64;

/// Capacity of each sender's queue.
pub const QUEUE_CAPACITY: usize = 1024;

/// Largest whisking frequency a command may ask for [Hz].
pub const MAX_WHISK_HZ: f64 = 100.0;
/// Largest base speed a command may ask for [m/s].
pub const MAX_SPEED_M_S: f64 = 10.0;
/// Largest base turning rate a command may ask for [rad/s].
pub const MAX_TURN_RAD_S: f64 = 100.0;
/// Most ticks one step command may ask for.
pub const MAX_STEP_TICKS: u64 = 100_000_000;

/// A validated command. Angles in rad, rates in rad/s, lengths in m, as everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Whisk sinusoidally at `frequency_hz` with `amplitude_rad`, starting from the current
    /// drive angle toward protraction (the angle stays continuous).
    Whisk {
        /// Frequency [Hz].
        frequency_hz: f64,
        /// Amplitude [rad].
        amplitude_rad: f64,
    },
    /// Move the drive to this angle at the largest allowed rate, then hold.
    Angle {
        /// Drive angle [rad] (added to every whisker's rest angle).
        angle_rad: f64,
    },
    /// Turn the drive at this rate until a range limit.
    Velocity {
        /// Rate [rad/s].
        rate_rad_s: f64,
    },
    /// Move the array's base with a constant planar twist in its own frame (ROS `cmd_vel`).
    Twist {
        /// Linear velocity (forward, left) [m/s].
        linear_m_s: [f64; 2],
        /// Angular velocity [rad/s], counter-clockwise.
        angular_rad_s: f64,
    },
    /// Stop advancing (realtime and fast clocks); commands are still taken.
    Pause,
    /// Advance again after a pause.
    Resume,
    /// Advance this many ticks (lockstep clock only).
    Step {
        /// Ticks.
        ticks: u64,
    },
    /// Return one whisker (by index) or all to rest: undeflected, not vibrating, free.
    Reset {
        /// Whisker index, or all.
        whisker: Option<u32>,
    },
}

impl Command {
    /// A short name for logs and records.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Whisk { .. } => "whisk",
            Self::Angle { .. } => "angle",
            Self::Velocity { .. } => "velocity",
            Self::Twist { .. } => "twist",
            Self::Pause => "pause",
            Self::Resume => "resume",
            Self::Step { .. } => "step",
            Self::Reset { .. } => "reset",
        }
    }
}

impl std::fmt::Display for Command {
    /// `name key=value …`, without commas (it goes into CSV cells and logs).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Whisk {
                frequency_hz,
                amplitude_rad,
            } => write!(
                f,
                "whisk frequency_hz={frequency_hz} amplitude_rad={amplitude_rad}"
            ),
            Self::Angle { angle_rad } => write!(f, "angle angle_rad={angle_rad}"),
            Self::Velocity { rate_rad_s } => write!(f, "velocity rate_rad_s={rate_rad_s}"),
            Self::Twist {
                linear_m_s,
                angular_rad_s,
            } => write!(
                f,
                "twist linear_x_m_s={} linear_y_m_s={} angular_rad_s={angular_rad_s}",
                linear_m_s[0], linear_m_s[1]
            ),
            Self::Pause => write!(f, "pause"),
            Self::Resume => write!(f, "resume"),
            Self::Step { ticks } => write!(f, "step ticks={ticks}"),
            Self::Reset { whisker: None } => write!(f, "reset"),
            Self::Reset { whisker: Some(i) } => write!(f, "reset whisker={i}"),
        }
    }
}

/// A command as a transport receives it: numbers not yet checked, whiskers by name.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandRequest {
    /// See [`Command::Whisk`].
    Whisk {
        /// Frequency [Hz].
        frequency_hz: f64,
        /// Amplitude [rad].
        amplitude_rad: f64,
    },
    /// See [`Command::Angle`].
    Angle {
        /// Angle [rad].
        angle_rad: f64,
    },
    /// See [`Command::Velocity`].
    Velocity {
        /// Rate [rad/s].
        rate_rad_s: f64,
    },
    /// See [`Command::Twist`].
    Twist {
        /// Linear velocity [m/s].
        linear_m_s: [f64; 2],
        /// Angular velocity [rad/s].
        angular_rad_s: f64,
    },
    /// See [`Command::Pause`].
    Pause,
    /// See [`Command::Resume`].
    Resume,
    /// See [`Command::Step`].
    Step {
        /// Ticks.
        ticks: u64,
    },
    /// See [`Command::Reset`]; `None` resets every whisker.
    Reset {
        /// Whisker name.
        whisker: Option<String>,
    },
}

/// Why a command was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CommandError {
    /// A value is NaN or infinite.
    #[error("{command}: `{field}` is {value}, not a finite number")]
    NotFinite {
        /// Command name.
        command: &'static str,
        /// Field.
        field: &'static str,
        /// Value.
        value: f64,
    },
    /// A value outside its allowed range.
    #[error("{command}: `{field}` = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Command name.
        command: &'static str,
        /// Field.
        field: &'static str,
        /// Value.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
    /// No whisker has this name.
    #[error("reset: no whisker is named `{0}`")]
    UnknownWhisker(String),
    /// A whisker index beyond the array.
    #[error("reset: there is no whisker {index} (the array has {count}, numbered from 0)")]
    NoSuchWhisker {
        /// Index asked for.
        index: u32,
        /// Whiskers in the array.
        count: usize,
    },
    /// The queue into the physics thread is full: the sender is faster than the commands are
    /// applied (at most 64 per batch of ticks).
    #[error("command queue full ({QUEUE_CAPACITY} pending): command dropped")]
    Flood,
    /// The engine has stopped.
    #[error("the engine has stopped")]
    Closed,
}

/// Why a valid command could not be applied at its tick (recorded in the frame's log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A step command outside the lockstep clock.
    StepNotLockstep,
    /// Pause or resume under the lockstep clock (which only advances on steps anyway).
    PauseLockstep,
    /// A reset of a whisker index beyond the array (a command that skipped validation).
    NoSuchWhisker,
}

impl Refusal {
    /// A short explanation.
    pub fn reason(self) -> &'static str {
        match self {
            Self::StepNotLockstep => "step commands need the lockstep clock",
            Self::PauseLockstep => "pause and resume do not apply to the lockstep clock",
            Self::NoSuchWhisker => "no whisker has this index",
        }
    }
}

/// A command as applied: the tick at whose start it took effect (the number of ticks done
/// before it), and whether it was refused there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedCommand {
    /// Tick of application.
    pub tick: u64,
    /// The command.
    pub command: Command,
    /// `Some` when refused at that tick.
    pub refused: Option<Refusal>,
}

/// Limits and names commands are checked against.
#[derive(Debug, Clone)]
pub struct Validator {
    names: Arc<[String]>,
    max_rate: f64,
    range: (f64, f64),
}

fn finite(command: &'static str, field: &'static str, value: f64) -> Result<f64, CommandError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CommandError::NotFinite {
            command,
            field,
            value,
        })
    }
}

fn within(
    command: &'static str,
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<f64, CommandError> {
    let v = finite(command, field, value)?;
    if (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(CommandError::OutOfRange {
            command,
            field,
            value: v,
            min,
            max,
        })
    }
}

impl Validator {
    /// Checks against these whisker names, the drive's rate limit [rad/s] and angle range [rad].
    pub fn new(names: Vec<String>, max_rate: f64, range: (f64, f64)) -> Self {
        Self {
            names: names.into(),
            max_rate,
            range,
        }
    }

    /// The drive's rate limit [rad/s].
    pub fn max_rate(&self) -> f64 {
        self.max_rate
    }

    /// The drive's angle range [rad].
    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    /// Validates a request: whisker names resolved, then [`Self::check_command`].
    pub fn check(&self, r: &CommandRequest) -> Result<Command, CommandError> {
        let c = match r {
            CommandRequest::Whisk {
                frequency_hz,
                amplitude_rad,
            } => Command::Whisk {
                frequency_hz: *frequency_hz,
                amplitude_rad: *amplitude_rad,
            },
            CommandRequest::Angle { angle_rad } => Command::Angle {
                angle_rad: *angle_rad,
            },
            CommandRequest::Velocity { rate_rad_s } => Command::Velocity {
                rate_rad_s: *rate_rad_s,
            },
            CommandRequest::Twist {
                linear_m_s,
                angular_rad_s,
            } => Command::Twist {
                linear_m_s: *linear_m_s,
                angular_rad_s: *angular_rad_s,
            },
            CommandRequest::Pause => Command::Pause,
            CommandRequest::Resume => Command::Resume,
            CommandRequest::Step { ticks } => Command::Step { ticks: *ticks },
            CommandRequest::Reset { whisker } => Command::Reset {
                whisker: match whisker {
                    None => None,
                    Some(name) => Some(
                        self.names
                            .iter()
                            .position(|n| n == name)
                            .ok_or_else(|| CommandError::UnknownWhisker(name.clone()))?
                            as u32,
                    ),
                },
            },
        };
        self.check_command(&c)
    }

    /// Checks a command built elsewhere (a replayed record, a caller of the engine's API)
    /// against the same limits as a request: finite values within range, an existing whisker.
    pub fn check_command(&self, c: &Command) -> Result<Command, CommandError> {
        Ok(match *c {
            Command::Whisk {
                frequency_hz,
                amplitude_rad,
            } => {
                let f = within("whisk", "frequency_hz", frequency_hz, 0.0, MAX_WHISK_HZ)?;
                let half = 0.5 * (self.range.1 - self.range.0);
                let a = within("whisk", "amplitude_rad", amplitude_rad, 0.0, half)?;
                let peak = a * 2.0 * std::f64::consts::PI * f;
                if peak > self.max_rate {
                    return Err(CommandError::OutOfRange {
                        command: "whisk",
                        field: "amplitude_rad·2π·frequency_hz (peak rate)",
                        value: peak,
                        min: 0.0,
                        max: self.max_rate,
                    });
                }
                Command::Whisk {
                    frequency_hz: f,
                    amplitude_rad: a,
                }
            }
            Command::Angle { angle_rad } => Command::Angle {
                angle_rad: within("angle", "angle_rad", angle_rad, self.range.0, self.range.1)?,
            },
            Command::Velocity { rate_rad_s } => Command::Velocity {
                rate_rad_s: within(
                    "velocity",
                    "rate_rad_s",
                    rate_rad_s,
                    -self.max_rate,
                    self.max_rate,
                )?,
            },
            Command::Twist {
                linear_m_s,
                angular_rad_s,
            } => {
                let speed = |field, v| within("twist", field, v, -MAX_SPEED_M_S, MAX_SPEED_M_S);
                Command::Twist {
                    linear_m_s: [
                        speed("linear_m_s[0]", linear_m_s[0])?,
                        speed("linear_m_s[1]", linear_m_s[1])?,
                    ],
                    angular_rad_s: within(
                        "twist",
                        "angular_rad_s",
                        angular_rad_s,
                        -MAX_TURN_RAD_S,
                        MAX_TURN_RAD_S,
                    )?,
                }
            }
            Command::Pause => Command::Pause,
            Command::Resume => Command::Resume,
            Command::Step { ticks } => {
                if ticks == 0 || ticks > MAX_STEP_TICKS {
                    return Err(CommandError::OutOfRange {
                        command: "step",
                        field: "ticks",
                        value: ticks as f64,
                        min: 1.0,
                        max: MAX_STEP_TICKS as f64,
                    });
                }
                Command::Step { ticks }
            }
            Command::Reset { whisker } => {
                if let Some(i) = whisker {
                    if i as usize >= self.names.len() {
                        return Err(CommandError::NoSuchWhisker {
                            index: i,
                            count: self.names.len(),
                        });
                    }
                }
                Command::Reset { whisker }
            }
        })
    }
}

/// Counters shared by all senders of one engine.
#[derive(Debug, Default)]
pub struct CommandCounters {
    /// Accepted into a queue.
    pub accepted: AtomicU64,
    /// Rejected by validation.
    pub invalid: AtomicU64,
    /// Rejected because a queue was full.
    pub flooded: AtomicU64,
}

/// The sending end of one command queue (one per transport or test). Not `Clone`: each
/// transport takes its own from the engine before it starts.
pub struct CommandSender {
    tx: rtrb::Producer<Command>,
    validator: Validator,
    counters: Arc<CommandCounters>,
}

impl CommandSender {
    /// Validates and queues a request; the error says why it was rejected (and it is counted).
    pub fn send(&mut self, r: &CommandRequest) -> Result<(), CommandError> {
        let c = self.validator.check(r);
        self.queue(c)
    }

    /// Queues a command built elsewhere (a replayed record), checked again as a request would
    /// be ([`Validator::check_command`]).
    pub fn send_command(&mut self, c: Command) -> Result<(), CommandError> {
        let c = self.validator.check_command(&c);
        self.queue(c)
    }

    fn queue(&mut self, checked: Result<Command, CommandError>) -> Result<(), CommandError> {
        let c = checked.inspect_err(|_| {
            self.counters.invalid.fetch_add(1, Ordering::Relaxed);
        })?;
        if self.tx.is_abandoned() {
            return Err(CommandError::Closed);
        }
        match self.tx.push(c) {
            Ok(()) => {
                self.counters.accepted.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(_) => {
                self.counters.flooded.fetch_add(1, Ordering::Relaxed);
                Err(CommandError::Flood)
            }
        }
    }

    /// The validator (names and limits).
    pub fn validator(&self) -> &Validator {
        &self.validator
    }
}

/// The physics thread's end of every command queue.
pub struct CommandInbox {
    queues: Vec<rtrb::Consumer<Command>>,
    next: usize,
    validator: Validator,
    counters: Arc<CommandCounters>,
}

impl CommandInbox {
    /// An inbox with no sender yet.
    pub fn new(validator: Validator) -> Self {
        Self {
            queues: Vec::new(),
            next: 0,
            validator,
            counters: Arc::new(CommandCounters::default()),
        }
    }

    /// A new sender (call before the run starts: the set of queues is fixed then).
    pub fn sender(&mut self) -> CommandSender {
        let (tx, rx) = rtrb::RingBuffer::new(QUEUE_CAPACITY);
        self.queues.push(rx);
        CommandSender {
            tx,
            validator: self.validator.clone(),
            counters: self.counters.clone(),
        }
    }

    /// The validator (names and limits).
    pub fn validator(&self) -> &Validator {
        &self.validator
    }

    /// The shared counters.
    pub fn counters(&self) -> &Arc<CommandCounters> {
        &self.counters
    }

    /// The next pending command, taking the queues in turn (fair between senders). No
    /// allocation.
    pub fn pop(&mut self) -> Option<Command> {
        let n = self.queues.len();
        for k in 0..n {
            let i = (self.next + k) % n;
            if let Ok(c) = self.queues[i].pop() {
                self.next = (i + 1) % n;
                return Some(c);
            }
        }
        None
    }

    /// Whether any queue holds a command.
    pub fn is_empty(&self) -> bool {
        self.queues.iter().all(|q| q.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v() -> Validator {
        Validator::new(vec!["C1".into(), "C2".into()], 20.0, (-1.0, 1.0))
    }

    #[test]
    fn bad_requests_are_rejected_with_a_reason() {
        let v = v();
        let bad = [
            CommandRequest::Angle {
                angle_rad: f64::NAN,
            },
            CommandRequest::Angle { angle_rad: 2.0 },
            CommandRequest::Velocity {
                rate_rad_s: f64::INFINITY,
            },
            CommandRequest::Velocity { rate_rad_s: -21.0 },
            CommandRequest::Whisk {
                frequency_hz: 8.0,
                amplitude_rad: 0.5, // peak 25 rad/s > 20
            },
            CommandRequest::Whisk {
                frequency_hz: -1.0,
                amplitude_rad: 0.1,
            },
            CommandRequest::Twist {
                linear_m_s: [0.0, f64::NAN],
                angular_rad_s: 0.0,
            },
            CommandRequest::Twist {
                linear_m_s: [0.0, 0.0],
                angular_rad_s: 1e9,
            },
            CommandRequest::Step { ticks: 0 },
            CommandRequest::Reset {
                whisker: Some("Z9".into()),
            },
        ];
        for r in &bad {
            let e = v.check(r).unwrap_err();
            assert!(!e.to_string().is_empty(), "{r:?}");
        }
        assert_eq!(
            v.check(&CommandRequest::Reset {
                whisker: Some("C2".into())
            }),
            Ok(Command::Reset { whisker: Some(1) })
        );
    }

    #[test]
    fn a_flood_is_rejected_and_counted_and_senders_take_turns() {
        let mut inbox = CommandInbox::new(v());
        let mut a = inbox.sender();
        let mut b = inbox.sender();
        for _ in 0..QUEUE_CAPACITY {
            a.send(&CommandRequest::Pause).unwrap();
        }
        assert_eq!(a.send(&CommandRequest::Pause), Err(CommandError::Flood));
        b.send(&CommandRequest::Resume).unwrap();
        assert_eq!(inbox.counters().flooded.load(Ordering::Relaxed), 1);
        assert_eq!(inbox.pop(), Some(Command::Pause));
        assert_eq!(inbox.pop(), Some(Command::Resume));
        assert_eq!(inbox.pop(), Some(Command::Pause));
    }
}
