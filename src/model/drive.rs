//! Whisking kinematics: the drive angle added to each whisker's rest angle (protraction +), and
//! the pose of the array's base.
//!
//! Kinds: constant rate, sinusoid, a piecewise-linear trajectory, and a commanded drive (angle or
//! velocity setpoints under rate and range limits) for closed-loop use. The drive is applied
//! exactly as configured from t = 0 with the whisker at rest: a constant rate is a velocity jump
//! at t = 0 and the whisker rings (design §4). Every kind is piecewise smooth; the instants
//! where the rate jumps ("kinks") are reported so that the dynamics apply them as impulses at
//! the right time, not at the next tick.

use thiserror::Error;

/// Drive angle and its time derivatives at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriveState {
    /// Angle [rad].
    pub angle: f64,
    /// Rate [rad/s].
    pub rate: f64,
    /// Acceleration [rad/s²] (between kinks).
    pub accel: f64,
}

/// A trajectory that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    /// Fewer than two samples.
    #[error("a trajectory needs at least two samples, got {0}")]
    TooShort(usize),
    /// Times not strictly increasing or not finite.
    #[error(
        "trajectory sample {index}: time {t} s is not finite or not after the previous sample"
    )]
    Times {
        /// 0-based sample index.
        index: usize,
        /// Offending time.
        t: f64,
    },
    /// A non-finite angle.
    #[error("trajectory sample {index}: angle {angle} is not finite")]
    Angle {
        /// 0-based sample index.
        index: usize,
        /// Offending angle.
        angle: f64,
    },
    /// A CSV line that is not `t_s,angle_deg`.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// A piecewise-linear angle trajectory; constant before the first and after the last sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    t: Vec<f64>,
    angle: Vec<f64>,
}

impl Trajectory {
    /// From samples (times [s] strictly increasing, angles [rad]).
    pub fn new(t: Vec<f64>, angle: Vec<f64>) -> Result<Self, TrajectoryError> {
        if t.len() < 2 || t.len() != angle.len() {
            return Err(TrajectoryError::TooShort(t.len().min(angle.len())));
        }
        for i in 0..t.len() {
            if !t[i].is_finite() || (i > 0 && t[i] <= t[i - 1]) {
                return Err(TrajectoryError::Times { index: i, t: t[i] });
            }
            if !angle[i].is_finite() {
                return Err(TrajectoryError::Angle {
                    index: i,
                    angle: angle[i],
                });
            }
        }
        Ok(Self { t, angle })
    }

    /// Parses CSV text of `t_s,angle_deg` lines (a header line and `#` comments are skipped).
    pub fn from_csv(text: &str) -> Result<Self, TrajectoryError> {
        let (mut t, mut a) = (Vec::new(), Vec::new());
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut parts = line.split(',').map(str::trim);
            let (Some(x), Some(y), None) = (parts.next(), parts.next(), parts.next()) else {
                return Err(TrajectoryError::Csv {
                    line: i + 1,
                    message: format!("expected two columns `t_s,angle_deg`, got `{line}`"),
                });
            };
            match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(x), Ok(y)) => {
                    t.push(x);
                    a.push(y.to_radians());
                }
                _ if t.is_empty() && x.parse::<f64>().is_err() => continue, // header
                _ => {
                    return Err(TrajectoryError::Csv {
                        line: i + 1,
                        message: format!("`{line}` is not two numbers"),
                    })
                }
            }
        }
        Self::new(t, a)
    }

    fn state(&self, t: f64) -> DriveState {
        let n = self.t.len();
        if t <= self.t[0] {
            return DriveState {
                angle: self.angle[0],
                ..Default::default()
            };
        }
        if t >= self.t[n - 1] {
            return DriveState {
                angle: self.angle[n - 1],
                ..Default::default()
            };
        }
        // Segment k with t_k ≤ t < t_{k+1}.
        let k = self.t.partition_point(|&x| x <= t) - 1;
        let rate = (self.angle[k + 1] - self.angle[k]) / (self.t[k + 1] - self.t[k]);
        DriveState {
            angle: self.angle[k] + rate * (t - self.t[k]),
            rate,
            accel: 0.0,
        }
    }

    fn rate_after(&self, k: usize) -> f64 {
        if k + 1 >= self.t.len() {
            0.0
        } else {
            (self.angle[k + 1] - self.angle[k]) / (self.t[k + 1] - self.t[k])
        }
    }
}

/// The commanded drive: a piecewise-linear angle following setpoints under limits.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandedDrive {
    /// Largest |rate| [rad/s].
    pub max_rate: f64,
    /// Allowed angle range [rad].
    pub range: (f64, f64),
    /// Start of the current linear segment [s].
    t_ref: f64,
    /// Angle at `t_ref`.
    angle_ref: f64,
    /// Rate of the segment.
    rate: f64,
    /// Where the segment stops (a target angle or a range limit), if it does.
    stop_angle: Option<f64>,
    /// A whisking segment instead: `angle_ref + A·sin(ω(t − t_ref))` with (ω [rad/s], A [rad]).
    whisk: Option<(f64, f64)>,
}

/// A setpoint for the commanded drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Move to this angle [rad] at the largest rate, then hold.
    Angle(f64),
    /// Turn at this rate [rad/s] (clamped to the limit) until a range limit.
    Velocity(f64),
    /// Whisk sinusoidally from the current angle, toward protraction first: frequency [Hz] and
    /// amplitude [rad]. The caller keeps `angle ± amplitude` and the peak rate within limits.
    Whisk {
        /// Frequency [Hz].
        frequency_hz: f64,
        /// Amplitude [rad].
        amplitude: f64,
    },
}

impl CommandedDrive {
    /// At rest at angle 0 (clamped into the range).
    pub fn new(max_rate: f64, range: (f64, f64)) -> Self {
        Self {
            max_rate,
            range,
            t_ref: 0.0,
            angle_ref: 0.0f64.clamp(range.0, range.1),
            rate: 0.0,
            stop_angle: None,
            whisk: None,
        }
    }

    /// Holding `angle` [rad] from time `t` (a drive taken over by commands keeps its angle).
    pub fn holding(angle: f64, t: f64, max_rate: f64, range: (f64, f64)) -> Self {
        Self {
            t_ref: t,
            angle_ref: angle,
            ..Self::new(max_rate, range)
        }
    }

    fn state(&self, t: f64) -> DriveState {
        let dt = (t - self.t_ref).max(0.0);
        if let Some((w, a)) = self.whisk {
            let (s, c) = (w * dt).sin_cos();
            return DriveState {
                angle: self.angle_ref + a * s,
                rate: a * w * c,
                accel: -a * w * w * s,
            };
        }
        let mut angle = self.angle_ref + self.rate * dt;
        let mut rate = self.rate;
        if let Some(stop) = self.stop_angle {
            if (self.rate > 0.0 && angle >= stop) || (self.rate < 0.0 && angle <= stop) {
                angle = stop;
                rate = 0.0;
            }
        }
        DriveState {
            angle,
            rate,
            accel: 0.0,
        }
    }

    /// When the current segment stops, if it does.
    fn stop_time(&self) -> Option<f64> {
        if self.whisk.is_some() {
            return None;
        }
        let stop = self.stop_angle?;
        (self.rate != 0.0).then(|| self.t_ref + (stop - self.angle_ref) / self.rate)
    }

    /// Applies a setpoint at time `t` (a tick boundary). Values are assumed validated.
    pub fn apply(&mut self, t: f64, sp: Setpoint) {
        let now = self.state(t);
        self.t_ref = t;
        self.angle_ref = now.angle;
        self.whisk = None;
        match sp {
            Setpoint::Whisk {
                frequency_hz,
                amplitude,
            } => {
                self.rate = 0.0;
                self.stop_angle = None;
                self.whisk = Some((2.0 * std::f64::consts::PI * frequency_hz, amplitude));
            }
            Setpoint::Angle(target) => {
                let target = target.clamp(self.range.0, self.range.1);
                let d = target - now.angle;
                self.rate = if d == 0.0 {
                    0.0
                } else {
                    self.max_rate.copysign(d)
                };
                self.stop_angle = Some(target);
            }
            Setpoint::Velocity(w) => {
                self.rate = w.clamp(-self.max_rate, self.max_rate);
                self.stop_angle = if self.rate > 0.0 {
                    Some(self.range.1)
                } else if self.rate < 0.0 {
                    Some(self.range.0)
                } else {
                    None
                };
            }
        }
    }
}

/// The whisking drive.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// Constant rate [rad/s] from t = 0.
    Constant {
        /// Rate [rad/s].
        rate: f64,
    },
    /// `offset + amplitude·sin(2πf·t + phase)`.
    Sinusoid {
        /// Frequency [Hz].
        frequency_hz: f64,
        /// Amplitude [rad].
        amplitude: f64,
        /// Offset [rad].
        offset: f64,
        /// Phase [rad].
        phase: f64,
    },
    /// Piecewise-linear trajectory.
    Trajectory(Trajectory),
    /// Setpoints from commands.
    Command(CommandedDrive),
}

impl Drive {
    /// The drive at time `t` [s] (t ≥ 0; the whisker is at rest before 0).
    pub fn state(&self, t: f64) -> DriveState {
        if t < 0.0 {
            return DriveState {
                angle: self.state(0.0).angle,
                ..Default::default()
            };
        }
        match self {
            Self::Constant { rate } => DriveState {
                angle: rate * t,
                rate: *rate,
                accel: 0.0,
            },
            Self::Sinusoid {
                frequency_hz,
                amplitude,
                offset,
                phase,
            } => {
                let w = 2.0 * std::f64::consts::PI * frequency_hz;
                let (s, c) = (w * t + phase).sin_cos();
                DriveState {
                    angle: offset + amplitude * s,
                    rate: amplitude * w * c,
                    accel: -amplitude * w * w * s,
                }
            }
            Self::Trajectory(tr) => tr.state(t),
            Self::Command(c) => c.state(t),
        }
    }

    /// Calls `f(time, Δrate)` for every jump of the rate in `(t0, t1]`, in time order. The start
    /// at t = 0 counts as a jump from rest.
    pub fn kinks(&self, t0: f64, t1: f64, mut f: impl FnMut(f64, f64)) {
        let inside = |t: f64| t > t0 && t <= t1;
        match self {
            Self::Constant { rate } => {
                if inside(0.0) && *rate != 0.0 {
                    f(0.0, *rate);
                }
            }
            Self::Sinusoid { .. } => {
                if inside(0.0) {
                    let r = self.state(0.0).rate;
                    if r != 0.0 {
                        f(0.0, r);
                    }
                }
            }
            Self::Trajectory(tr) => {
                let start = tr.t.partition_point(|&x| x <= t0);
                for k in start..tr.t.len() {
                    let tk = tr.t[k];
                    if tk > t1 {
                        break;
                    }
                    if tk < 0.0 {
                        continue;
                    }
                    let before = if k == 0 { 0.0 } else { tr.rate_after(k - 1) };
                    let jump = tr.rate_after(k) - before;
                    if jump != 0.0 {
                        f(tk, jump);
                    }
                }
            }
            Self::Command(c) => {
                if let Some(ts) = c.stop_time() {
                    if inside(ts) {
                        f(ts, -c.rate);
                    }
                }
            }
        }
    }

    /// The drive as a commanded drive from time `t` on: itself if it is one, otherwise a
    /// commanded drive holding the current angle under the given limits (the caller applies
    /// the setpoint and the rate jump). The drive it replaced is returned, so that the caller
    /// decides where it is freed.
    pub fn commanded_at(
        &mut self,
        t: f64,
        max_rate: f64,
        range: (f64, f64),
    ) -> (&mut CommandedDrive, Option<Drive>) {
        let old = if matches!(self, Self::Command(_)) {
            None
        } else {
            let angle = self.state(t).angle;
            Some(std::mem::replace(
                self,
                Self::Command(CommandedDrive::holding(angle, t, max_rate, range)),
            ))
        };
        match self {
            Self::Command(c) => (c, old),
            _ => unreachable!("just made a commanded drive"),
        }
    }

    /// An upper bound of |rate| over all time, for contact scheduling.
    pub fn max_rate(&self) -> f64 {
        match self {
            Self::Constant { rate } => rate.abs(),
            Self::Sinusoid {
                frequency_hz,
                amplitude,
                ..
            } => (amplitude * 2.0 * std::f64::consts::PI * frequency_hz).abs(),
            Self::Trajectory(tr) => (0..tr.t.len())
                .map(|k| tr.rate_after(k).abs())
                .fold(0.0, f64::max),
            Self::Command(c) => c.max_rate,
        }
    }
}

/// Pose of the array's base in the scene: position [m], heading [rad], and a constant twist
/// (velocity in the base's own frame, as ROS `cmd_vel`) since `t_ref`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BaseMotion {
    /// Position at `t_ref` [m].
    pub position: [f64; 2],
    /// Heading at `t_ref` [rad].
    pub heading: f64,
    /// Linear velocity in the base frame [m/s].
    pub linear: [f64; 2],
    /// Angular velocity [rad/s].
    pub angular: f64,
    /// Time the twist started [s].
    pub t_ref: f64,
}

/// Position, velocity and acceleration of a point and the heading at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PointMotion {
    /// Position [m].
    pub position: [f64; 2],
    /// Velocity [m/s].
    pub velocity: [f64; 2],
    /// Acceleration [m/s²].
    pub accel: [f64; 2],
    /// Heading of the base [rad].
    pub heading: f64,
    /// Heading rate [rad/s].
    pub heading_rate: f64,
}

impl BaseMotion {
    /// A base at rest.
    pub fn at_rest(position: [f64; 2], heading: f64) -> Self {
        Self {
            position,
            heading,
            ..Default::default()
        }
    }

    /// Whether the base does not move (no twist).
    #[inline]
    pub fn is_still(&self) -> bool {
        self.linear == [0.0, 0.0] && self.angular == 0.0
    }

    /// Motion of the point with base-frame offset `offset` [m] at time `t` (exact for a constant
    /// twist: the base moves on a circle or a line).
    pub fn point(&self, offset: [f64; 2], t: f64) -> PointMotion {
        if self.is_still() {
            let (s, c) = self.heading.sin_cos();
            return PointMotion {
                position: [
                    self.position[0] + c * offset[0] - s * offset[1],
                    self.position[1] + s * offset[0] + c * offset[1],
                ],
                heading: self.heading,
                ..Default::default()
            };
        }
        let tau = t - self.t_ref;
        let w = self.angular;
        let h = self.heading + w * tau;
        // Base origin: integral of R(h(τ))·v.
        let (v0, v1) = (self.linear[0], self.linear[1]);
        let (sh0, ch0) = self.heading.sin_cos();
        let (sh, ch) = h.sin_cos();
        let disp = if w.abs() * tau.abs() < 1e-9 {
            [(ch0 * v0 - sh0 * v1) * tau, (sh0 * v0 + ch0 * v1) * tau]
        } else {
            // ∫ R(h0 + wτ) v dτ = (1/w)·[R'(h) − R'(h0)] v with R' the rotation by +90° applied.
            let (a, b) = ((sh - sh0) / w, (ch - ch0) / w);
            [a * v0 + b * v1, -b * v0 + a * v1]
        };
        let origin = [self.position[0] + disp[0], self.position[1] + disp[1]];
        let vel0 = [ch * v0 - sh * v1, sh * v0 + ch * v1];
        let off = [
            ch * offset[0] - sh * offset[1],
            sh * offset[0] + ch * offset[1],
        ];
        PointMotion {
            position: [origin[0] + off[0], origin[1] + off[1]],
            // v = v_origin + ω × offset; a = ω × v_origin − ω²·offset
            velocity: [vel0[0] - w * off[1], vel0[1] + w * off[0]],
            accel: [-w * vel0[1] - w * w * off[0], w * vel0[0] - w * w * off[1]],
            heading: h,
            heading_rate: w,
        }
    }

    /// The mirror image across the x axis (y → −y): headings and turning rates change sign.
    pub fn mirrored(&self) -> Self {
        Self {
            position: [self.position[0], -self.position[1]],
            heading: -self.heading,
            linear: [self.linear[0], -self.linear[1]],
            angular: -self.angular,
            t_ref: self.t_ref,
        }
    }

    /// Changes the twist at time `t`, keeping the pose continuous.
    pub fn set_twist(&mut self, t: f64, linear: [f64; 2], angular: f64) {
        let now = self.point([0.0, 0.0], t);
        self.position = now.position;
        self.heading = now.heading;
        self.linear = linear;
        self.angular = angular;
        self.t_ref = t;
    }

    /// Largest speed of any point within `radius` of the base origin [m/s].
    pub fn max_speed(&self, radius: f64) -> f64 {
        (self.linear[0].hypot(self.linear[1])) + self.angular.abs() * radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deriv(d: &Drive, t: f64) -> (f64, f64) {
        let h = 1e-6;
        (
            (d.state(t + h).angle - d.state(t - h).angle) / (2.0 * h),
            (d.state(t + h).rate - d.state(t - h).rate) / (2.0 * h),
        )
    }

    #[test]
    fn sinusoid_rates_are_derivatives() {
        let d = Drive::Sinusoid {
            frequency_hz: 8.0,
            amplitude: 0.6,
            offset: 0.1,
            phase: 0.3,
        };
        for t in [0.01, 0.05, 0.2] {
            let (r, a) = deriv(&d, t);
            let s = d.state(t);
            assert!((r - s.rate).abs() < 1e-6 && (a - s.accel).abs() < 1e-3);
        }
        let mut kinks = vec![];
        d.kinks(-1.0, 1.0, |t, j| kinks.push((t, j)));
        assert_eq!(kinks, vec![(0.0, d.state(0.0).rate)]);
    }

    #[test]
    fn trajectory_interpolates_and_reports_kinks() {
        let tr =
            Trajectory::from_csv("t_s,angle_deg\n0,0\n0.1,10\n0.3,10\n# note\n0.4,0\n").unwrap();
        let d = Drive::Trajectory(tr);
        assert!((d.state(0.05).angle - 5f64.to_radians()).abs() < 1e-15);
        assert!((d.state(0.05).rate - 100f64.to_radians()).abs() < 1e-12);
        assert_eq!(d.state(0.2).rate, 0.0);
        assert!((d.state(1.0).angle).abs() < 1e-15);
        let mut k = vec![];
        d.kinks(-0.01, 1.0, |t, j| k.push((t, j)));
        let r = 100f64.to_radians();
        assert_eq!(k.len(), 4);
        assert!(
            (k[0].1 - r).abs() < 1e-12
                && (k[1].1 + r).abs() < 1e-12
                && k[2].0 == 0.3
                && k[3].0 == 0.4
        );
        assert!(Trajectory::from_csv("0,0\n0,1\n").is_err());
        assert!(matches!(
            Trajectory::from_csv("0,0\nx,1\n"),
            Err(TrajectoryError::Csv { line: 2, .. })
        ));
    }

    #[test]
    fn commanded_drive_obeys_limits() {
        let mut c = CommandedDrive::new(1.0, (-0.5, 0.5));
        c.apply(0.0, Setpoint::Velocity(3.0));
        let d = Drive::Command(c.clone());
        assert_eq!(d.state(0.2).rate, 1.0);
        assert_eq!(d.state(1.0).angle, 0.5);
        assert_eq!(d.state(1.0).rate, 0.0);
        let mut k = vec![];
        d.kinks(0.0, 1.0, |t, j| k.push((t, j)));
        assert_eq!(k, vec![(0.5, -1.0)]);
        c.apply(1.0, Setpoint::Angle(-0.25));
        let d = Drive::Command(c);
        assert!((d.state(1.5).angle - 0.0).abs() < 1e-12);
        assert_eq!(d.state(3.0).angle, -0.25);
    }

    #[test]
    fn base_motion_is_consistent() {
        let mut b = BaseMotion::at_rest([0.01, 0.0], 0.3);
        b.set_twist(0.0, [0.05, 0.01], 2.0);
        let off = [0.002, 0.001];
        let h = 1e-6;
        for t in [0.0, 0.1, 0.7] {
            let p = b.point(off, t);
            let (pp, pm) = (b.point(off, t + h), b.point(off, t - h));
            for k in 0..2 {
                assert!(
                    ((pp.position[k] - pm.position[k]) / (2.0 * h) - p.velocity[k]).abs() < 1e-8
                );
                assert!(((pp.velocity[k] - pm.velocity[k]) / (2.0 * h) - p.accel[k]).abs() < 1e-6);
            }
        }
    }
}
