//! One whisker through time: drive → contact phase → quasi-static equilibrium → modal dynamics
//! → base signals. Pure and deterministic; [`WhiskerSim::step`] allocates nothing.
//!
//! **Frames.** The dynamics live in the frame of the whisker's base (translating and rotating
//! with it). There the modes see the inertial forcing of the base's motion (its normal
//! acceleration and the angular acceleration, eq 42 with U_qs the rigid motion) and, in contact,
//! the quasi-static deflection `U_qs = d·φ_d + a·φ_a` (small-angle static shapes of the current
//! basis: φ_d with unit displacement and, for a face, φ_a with unit slope at ε). Its amplitude is
//! set by the nonlinear equilibrium: d matches its base curvature exactly, a its contact slope,
//! so κ stays continuous at detachment and everything reduces to the paper's small-angle model
//! (eqs 42–45) for small deflections.
//!
//! **Phases and events.** Free → contact (rolling over a vertex or a pole, the tip on a face or
//! pole: pinned modes; tangent to a face: clamped modes) → free at detachment (N → 0) or slip-off
//! (the contact reaches the tip), plus rolling → sliding when the whisker beyond a corner comes
//! to lie along a face, sliding → rolling at the end of a face ("roll"), and snap at a fold of
//! the solution branch. Every transition is located in time by root finding (independent of the
//! step) and changes the mode basis with continuity of U and U̇. The basis also follows the
//! drift of ε beyond `drift_tolerance`, to the nearest node of the mode table (see [`drift`]).
//! Friction reverses direction through a stick phase.

// The phase holds its knots by value and solve errors carry their state by value: both are rare
// or bounded, and boxing them would allocate on the physics thread.
#![allow(clippy::large_enum_variant, clippy::result_large_err)]

mod basis_changes;
mod bracket;
pub mod drift;
pub(crate) mod drive_grid;
mod events;
mod landing;
#[cfg(test)]
mod onset_tests;
mod recall;
pub mod track;
mod transitions;

use std::sync::Arc;

use crate::model::contact::{add, Obstacle, Probe, RestPolyline, Shape, Touch, V2};
use crate::model::drive::{BaseMotion, Drive, DriveState};
use crate::model::dynamics::profile::QsProfile;
use crate::model::dynamics::projection::{
    project_jump, project_profile, reproject, reproject_with, BasisRef, QsJump, TupleGrid,
};
use crate::model::dynamics::{dynamic_curvature, ModalState, Propagator, StepCoeffs};
use crate::model::modes::{ExactModes, ModeBasis, ModeError, ModeTable, TipCondition};
use crate::model::prefetch::prefetch;
use crate::model::rounding::floor_nonneg;
use crate::model::statics::{
    self, Clamp, ContactSpec, Friction, Motion, Solution, StaticsError, Surface, Unknowns,
    WhiskerPoint,
};
use crate::model::whisker::Whisker;
use basis_changes::{BasisChanges, ChangeKey};
use bracket::Bracket;
use drift::{DriftLadder, NodeRows, ShapeProjections};
use drive_grid::DriveGrid;
use track::{
    extrapolate_cubic, hermite, Interp, Knot, KnotSolution, PastKnot, PredictorMiss, StepCubics,
    NQ, Q_A, Q_FX, Q_FY, Q_M0, Q_N, Q_SIGMA, Q_X, Q_Y,
};

/// Everything the whiskers share: obstacles, the whisking drive and the array's base motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Whisking drive (added to every whisker's rest angle).
    pub drive: Drive,
    /// The array's base pose and twist.
    pub base: BaseMotion,
    /// The drive at grid times ahead, filled by the [`crate::engine::stepper::Stepper`] that
    /// owns the scene (empty otherwise: the drive is evaluated at each use).
    pub(crate) drive_grid: DriveGrid,
}

impl Scene {
    /// A scene of these obstacles, drive and base motion.
    pub fn new(obstacles: Vec<Obstacle>, drive: Drive, base: BaseMotion) -> Self {
        Self {
            obstacles,
            drive,
            base,
            drive_grid: DriveGrid::default(),
        }
    }

    /// The scene mirrored across the x axis (y → −y), seen by mirrored whiskers. The drive is
    /// unchanged: it is the protraction angle, positive in each whisker's own frame.
    pub fn mirrored(&self) -> Self {
        Self {
            obstacles: self.obstacles.iter().map(Obstacle::mirrored).collect(),
            drive: self.drive.clone(),
            base: self.base.mirrored(),
            drive_grid: self.drive_grid.clone(),
        }
    }

    /// The drive state at time `t` [s]: from the grid's table when `t` is in it.
    #[inline]
    pub fn drive_state(&self, t: f64) -> DriveState {
        self.drive_grid
            .get(t)
            .unwrap_or_else(|| self.drive.state(t))
    }
}

/// One physics step `[t0, t1]` [s] of a scene, with what all whiskers share at its ends (the drive
/// state), computed once per tick rather than once per whisker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Start of the step [s].
    pub t0: f64,
    /// End of the step [s].
    pub t1: f64,
    /// The drive at t0 and at t1 (evaluated once for the whole array).
    drive_start: DriveState,
    drive_end: DriveState,
    /// No drive kink inside the step (the common case: every whisker can take it whole).
    smooth: bool,
    /// The physics step of the scene's drive grid [s], and [`Tick::is_whole`] for it,
    /// evaluated once for the whole array.
    grid_dt: f64,
    whole_on_grid: bool,
}

impl Tick {
    /// The step `[t0, t1]` of `scene`.
    pub fn new(scene: &Scene, t0: f64, t1: f64) -> Self {
        Self::after(None, scene, t0, t1)
    }

    /// [`Self::new`], taking the drive at t0 from the step `prev` when it ended there (the
    /// same evaluation).
    pub fn after(prev: Option<&Self>, scene: &Scene, t0: f64, t1: f64) -> Self {
        let mut smooth = true;
        scene.drive.kinks(t0, t1, |_, _| smooth = false);
        let drive_start = match prev {
            Some(p) if p.t1 == t0 => p.drive_end,
            _ => scene.drive_state(t0),
        };
        let grid_dt = scene.drive_grid.dt();
        Self {
            t0,
            t1,
            drive_start,
            drive_end: scene.drive_state(t1),
            smooth,
            grid_dt,
            whole_on_grid: Self::whole_step_of(smooth, t0, t1, grid_dt),
        }
    }

    /// Whether the step is one whole physics step of `dt` [s] without a drive kink: what a
    /// whisker must know of it to take it whole (t1 − t0 differs from dt by rounding, ~1e-16·t).
    #[inline]
    pub fn is_whole(&self, dt: f64) -> bool {
        if dt == self.grid_dt {
            self.whole_on_grid
        } else {
            Self::whole_step_of(self.smooth, self.t0, self.t1, dt)
        }
    }

    #[inline(always)]
    fn whole_step_of(smooth: bool, t0: f64, t1: f64, dt: f64) -> bool {
        smooth && (t1 - t0 - dt).abs() <= 1e-9 * dt
    }
}

/// A whisker placed in the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct WhiskerSetup {
    /// Name.
    pub name: String,
    /// Geometry and material.
    pub whisker: Whisker,
    /// Base position in the array frame [m].
    pub base_offset_m: V2,
    /// Base tangent angle at zero drive, relative to the array heading [rad].
    pub rest_angle_rad: f64,
    /// Intrinsic curvature A of y = A·x² [1/m]; > 0 curls toward protraction.
    pub curvature_per_m: f64,
    /// Height of the whisker's plane [m].
    pub plane_height_m: f64,
    /// A whisker whose protraction is clockwise in the world (the left side of a face): it is
    /// simulated in the frame mirrored across the x axis (y → −y), where its protraction is
    /// counter-clockwise; `base_offset_m` and `rest_angle_rad` are given in that frame. The
    /// engine mirrors the scene in and the samples out ([`Scene::mirrored`],
    /// [`WhiskerSample::mirror`]).
    pub mirrored: bool,
}

/// Numerical parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimParams {
    /// Physics step [s].
    pub dt: f64,
    /// Modes per whisker.
    pub modes: usize,
    /// Largest number of physics steps between quasi-static solves in contact (adaptive below).
    pub statics_interval: u32,
    /// ε drift that triggers a re-projection on the modes at the new ε.
    pub drift_tolerance: f64,
    /// Bound on the estimated interpolation error of the quasi-static track between knots,
    /// relative to the base moment (absolute in ε); the knot interval adapts to it.
    pub statics_tolerance: f64,
    /// Equilibria remembered per whisker and recalled when the same problem comes back (a
    /// periodic scene); 0 solves every time.
    pub recall_equilibria: usize,
    /// Basis changes remembered per whisker with what they derive from the two bases alone
    /// (exact: any number gives the same results, 0 only slower). Not a configuration key.
    pub recall_basis_changes: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 5e-5,
            modes: 8,
            statics_interval: 200,
            drift_tolerance: 0.002,
            statics_tolerance: 1e-6,
            recall_equilibria: 2048,
            // The 54-whisker array at a wall meets 366 distinct changes, seven per whisker;
            // sixteen leave room for more obstacles at ~2 KB each.
            recall_basis_changes: 16,
        }
    }
}

/// Exact free modes of one tip ratio.
#[derive(Debug, Clone)]
pub struct FreeModes {
    /// The modes.
    pub exact: ExactModes,
    /// Their basis.
    pub basis: ModeBasis,
    /// Their tuples on a grid over the whisker (fast evaluation at a contact point).
    pub grid: TupleGrid,
}

/// Mode tables shared by all whiskers, and the free modes per tip ratio.
#[derive(Debug, Clone)]
pub struct ModeBank {
    /// Pinned condition.
    pub pinned: ModeTable,
    /// Clamped condition.
    pub clamped: ModeTable,
    /// The pinned table's nodes with their overlaps (for drift).
    pub pinned_ladder: DriftLadder,
    /// The clamped table's nodes with their overlaps (for drift).
    pub clamped_ladder: DriftLadder,
    free: Vec<(f64, Arc<FreeModes>)>,
}

impl ModeBank {
    /// The drift ladder of tip condition `cond` (pinned, or clamped otherwise).
    #[inline]
    pub(crate) fn ladder(&self, cond: TipCondition) -> &DriftLadder {
        match cond {
            TipCondition::Pinned => &self.pinned_ladder,
            _ => &self.clamped_ladder,
        }
    }

    /// Tables over ε ∈ [lo, 0.95] (lo = the smallest tip ratio) and free modes for each tip
    /// ratio, `n` modes.
    pub fn new(tip_ratios: &[f64], n: usize) -> Result<Self, ModeError> {
        let lo = tip_ratios.iter().copied().fold(0.5f64, f64::min).min(0.5) * 0.999;
        let build = |cond| -> Result<(ModeTable, DriftLadder), ModeError> {
            let t = ModeTable::build(cond, n, lo, 0.95, ModeTable::DEFAULT_SPACING)?;
            let l = DriftLadder::build(&t, n)?;
            Ok((t, l))
        };
        let (pinned, clamped) = std::thread::scope(|s| {
            let p = s.spawn(|| build(TipCondition::Pinned));
            let c = build(TipCondition::Clamped);
            (p.join().expect("table thread"), c)
        });
        let ((pinned, pinned_ladder), (clamped, clamped_ladder)) = (pinned?, clamped?);
        let mut free: Vec<(f64, Arc<FreeModes>)> = Vec::new();
        for &r in tip_ratios {
            if free.iter().any(|(x, _)| *x == r) {
                continue;
            }
            let exact = ExactModes::solve(TipCondition::Free, r, n)?;
            let basis = ModeBasis::from_exact(&exact.modes);
            let grid = TupleGrid::new(&exact.modes, r);
            free.push((r, Arc::new(FreeModes { exact, basis, grid })));
        }
        Ok(Self {
            pinned,
            clamped,
            pinned_ladder,
            clamped_ladder,
            free,
        })
    }

    fn free_for(&self, s_tip: f64) -> Arc<FreeModes> {
        self.free
            .iter()
            .find(|(x, _)| *x == s_tip)
            .map(|(_, m)| m.clone())
            .expect("free modes for every whisker's tip ratio")
    }
}

/// Contact phase as reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhaseKind {
    /// In air.
    Free,
    /// Pinned modes: over a vertex or pole, or the tip on a surface.
    Rolling,
    /// Clamped modes: tangent to a face.
    Sliding,
}

impl PhaseKind {
    /// Name used in CSV and messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Rolling => "rolling",
            Self::Sliding => "sliding",
        }
    }
}

/// Event bits (a sample carries the events of its interval).
pub mod event {
    /// First contact.
    pub const CONTACT: u32 = 1;
    /// Rolling → sliding.
    pub const SLIDE: u32 = 2;
    /// Sliding → rolling (a face ended at a corner, or its contact reached the tip).
    pub const ROLL: u32 = 4;
    /// Detachment (the contact force vanished).
    pub const DETACH: u32 = 8;
    /// Slip-off (the contact reached the tip).
    pub const SLIP_OFF: u32 = 16;
    /// Snap (a fold of the equilibrium branch, or a failed solve).
    pub const SNAP: u32 = 32;
    /// Names in bit order.
    pub const NAMES: [&str; 6] = ["contact", "slide", "roll", "detach", "slip_off", "snap"];
}

/// Validity flag bits.
pub mod flag {
    /// The quasi-static deflection angle exceeds the small-angle range (0.5 rad).
    pub const LARGE_DEFLECTION: u32 = 1;
    /// The deflected whisker touches a second obstacle or feature (ignored by the model).
    pub const SECOND_CONTACT: u32 = 2;
    /// A static solve failed; the whisker was released (see the diagnostics).
    pub const SOLVE_FAILED: u32 = 4;
    /// ε lies outside the mode tables (clamped to them).
    pub const OUTSIDE_TABLE: u32 = 8;
    /// Friction has no quasi-static answer (a Painlevé-type jam), so the contact runs
    /// frictionless from this sample on, until its next transition. Either a contact could not
    /// start with friction (sliding with this μ would need a pulling force, and the contact
    /// slips to first order so it cannot stick), or a stuck contact's branch ended where no
    /// sliding equilibrium exists at its μ.
    pub const FRICTION_JAM: u32 = 16;
    /// The flags a sample reports for its own step only (all of them): cleared after each.
    pub const TRANSIENT: u32 =
        LARGE_DEFLECTION | SECOND_CONTACT | SOLVE_FAILED | OUTSIDE_TABLE | FRICTION_JAM;
    /// Names in bit order.
    pub const NAMES: [&str; 5] = [
        "large_deflection",
        "second_contact",
        "solve_failed",
        "outside_table",
        "friction_jam",
    ];
}

/// Equilibria deflected more than this from the rest shape anywhere along the whisker [rad] are
/// not followed (the whisker is folded back on itself: outside the model, and the solver's
/// branch there is unreliable); the whisker snaps instead.
const MAX_DEFLECTION_RAD: f64 = 2.5;

/// Smallest base moment (reduced, m₀ = κ·L) the knot spacing control measures errors against:
/// 0.01, i.e. κ ≈ 0.3 /m on a 3 cm whisker (a lighter contact is controlled absolutely).
const M0_SCALE_FLOOR: f64 = 0.01;

/// How far apart two values (or rates) of the track are, as the knot control measures it:
/// relative to the moment scale `m_scale` in m₀ (κ_qs), absolute in σ_c (ε).
fn track_distance(a: &[f64], b: &[f64], m_scale: f64) -> f64 {
    ((a[Q_M0] - b[Q_M0]).abs() / m_scale).max((a[Q_SIGMA] - b[Q_SIGMA]).abs())
}

/// How far ahead [physics steps] a new contact reads the direction in which it will slide when
/// its first-order slip vanishes (see `solve_new_contact`).
const START_LOOKAHEAD_STEPS: f64 = 2.0;

/// How far before a fold [physics steps] the release velocity of a snap is read.
const FOLD_LEAD_STEPS: f64 = 2.0;

/// Largest change of the base moment, relative to the load (|m₀| + |F̃|), with which a contact
/// that moves onto another surface element counts as carrying its equilibrium over (see
/// `carry_over`); the event's location tolerance is far below it.
const CARRY_OVER_TOL: f64 = 1e-3;

/// Breakpoints (knots, events, kinks, first contacts) one physics step may hold; more means
/// events re-firing at one instant (see `advance_by_breakpoints`).
const MAX_BREAKPOINTS_PER_STEP: usize = 64;

/// Steps of the friction-coefficient homotopy by which a stuck contact at the end of its branch
/// reaches the sliding equilibrium it slips to (see `slip_through_fold`).
const SLIP_HOMOTOPY_STEPS: usize = 4;

/// Event instants are located to this [s] (regula falsi between knots), …
const EVENT_TIME_TOL_S: f64 = 1e-12;
/// … the end of a branch to this (bisection on solves, which fail past it) …
const FOLD_TIME_TOL_S: f64 = 1e-8;
/// … and a first touch to this (bisection on the rest shape's penetration).
const CONTACT_TIME_TOL_S: f64 = 1e-13;

/// A tolerance in time at `t` [s]: `abs`, or 8 ulps of t where that is coarser (after about
/// 10⁴ s). Absolute, so that the same event whisk after whisk is located by the same iterations
/// (a tolerance relative to t would stop them elsewhere every cycle, and the solves at the
/// event would not repeat).
fn time_tol(abs: f64, t: f64) -> f64 {
    abs.max(8.0 * f64::EPSILON * t.abs())
}

/// Friction transitions this close in time [s] fall at one instant (event locations differ by
/// round-off, ~1e-12 s; a physics step is 50 µs at 20 kHz).
const FRICTION_INSTANT_S: f64 = 1e-9;

/// How close to the tip (reduced arc length, 3 µm on a 3 cm whisker) a tangent contact's
/// branch may end for the whisker to roll onto its tip rather than snap (see `transition`).
const TIP_FOLD_TOL: f64 = 1e-4;

/// Deflection angle above which [`flag::LARGE_DEFLECTION`] is raised [rad] (the paper's
/// criterion for the small-angle dynamics, Results: "deflection angle smaller than 0.5").
pub const LARGE_DEFLECTION_RAD: f64 = 0.5;

/// The base signals of one whisker at one instant (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiskerSample {
    /// Base curvature κ = κ_qs + κ_dyn [1/m].
    pub kappa_per_m: f64,
    /// dκ/dt [1/(m·s)].
    pub dkappa_per_m_s: f64,
    /// Base bending moment M = E·I_base·κ [N·m].
    pub moment_nm: f64,
    /// Quasi-static part κ_qs [1/m].
    pub kappa_qs_per_m: f64,
    /// Contact phase.
    pub phase: PhaseKind,
    /// Contact position ε (NaN when free).
    pub contact_s: f64,
    /// Contact point [m] (NaN when free).
    pub contact_point_m: V2,
    /// Contact force on the whisker [N] (zero when free).
    pub force_n: V2,
    /// Base tangent angle [rad].
    pub base_angle_rad: f64,
    /// Base position [m].
    pub base_position_m: V2,
    /// Index of the obstacle in contact (usize::MAX when free).
    pub obstacle: usize,
    /// Validity flags ([`flag`]).
    pub flags: u32,
    /// Events since the previous sample ([`event`]).
    pub events: u32,
}

impl Default for WhiskerSample {
    fn default() -> Self {
        Self {
            kappa_per_m: 0.0,
            dkappa_per_m_s: 0.0,
            moment_nm: 0.0,
            kappa_qs_per_m: 0.0,
            phase: PhaseKind::Free,
            contact_s: f64::NAN,
            contact_point_m: [f64::NAN; 2],
            force_n: [0.0; 2],
            base_angle_rad: 0.0,
            base_position_m: [0.0; 2],
            obstacle: usize::MAX,
            flags: 0,
            events: 0,
        }
    }
}

impl WhiskerSample {
    /// Maps a sample of a mirrored whisker back to the world (y → −y; angles change sign). The
    /// signals κ, dκ/dt, M are relative to protraction and do not change.
    pub fn mirror(&mut self) {
        self.base_angle_rad = -self.base_angle_rad;
        self.base_position_m[1] = -self.base_position_m[1];
        self.contact_point_m[1] = -self.contact_point_m[1];
        self.force_n[1] = -self.force_n[1];
    }
}

/// A failure of the quasi-static model, reported with its state (the whisker is released,
/// never silently; its samples carry [`flag::SOLVE_FAILED`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Time [s].
    pub t: f64,
    /// What failed.
    pub error: Problem,
}

/// What a [`Diagnostic`] reports.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// A static solve failed, with the state that caused it; the whisker was released (or, a
    /// first contact, stays free).
    #[error("{0}; the whisker was released or stays free")]
    Solve(StaticsError),
    /// Released while its rest shape penetrates an obstacle, the whisker found no equilibrium
    /// on it to land on; it is let through the obstacle until clear of it.
    #[error(
        "released inside obstacle {obstacle} at base angle {base_angle_rad} rad, the whisker \
         found no equilibrium on it to land on; it passes through until clear"
    )]
    NoLanding {
        /// Index of the obstacle in the scene.
        obstacle: usize,
        /// Base tangent angle [rad].
        base_angle_rad: f64,
    },
    /// Events kept re-firing at one instant (more breakpoints in one physics step than any
    /// contact needs); the whisker was released.
    #[error(
        "contact events kept re-firing at one instant (over {MAX_BREAKPOINTS_PER_STEP} in one \
         physics step); the whisker was released"
    )]
    EventLoop,
    /// Friction flipped between sticking and sliding at one instant with neither consistent,
    /// and the frictionless contact could not be continued from it; the whisker was released
    /// and passes through the obstacle until clear.
    #[error(
        "friction flipped between sticking and sliding at one instant and no frictionless \
         equilibrium continues it; the whisker was released and passes through until clear"
    )]
    FrictionChatter,
}

/// Which feature of which obstacle is touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feature {
    Vertex(usize),
    Face(usize),
    TipFace(usize),
    Circle,
    TipCircle,
}

impl Feature {
    fn condition(self) -> TipCondition {
        match self {
            Self::Face(_) => TipCondition::Clamped,
            _ => TipCondition::Pinned,
        }
    }
}

/// Event function indices.
const EV_NORMAL: usize = 0;
const EV_TIP: usize = 1;
const EV_FACE_START: usize = 2;
const EV_FACE_END: usize = 3;
const EV_SLIDE_PREV: usize = 4;
const EV_SLIDE_NEXT: usize = 5;
const EV_FLATTEN: usize = 6;
const EV_FRICTION: usize = 7;
const EV_FOLD: usize = 8;
const EV_QUASI_STATIC: usize = 9;
const NE: usize = 10;

#[derive(Debug, Clone, Copy)]
struct ContactState {
    obstacle: usize,
    feature: Feature,
    a: Knot,
    b: Knot,
    /// Event at b.t still to be applied.
    pending: Option<usize>,
    /// Sign of det J along the current branch.
    det_sign: f64,
    /// Steps to the next knot (adapted to the curvature of the path).
    interval: u32,
    /// The knot before a on the same smooth stretch of the path (none after a contact starts,
    /// an event or a friction change): with a, the cubic predictor of the next knot.
    prev: Option<PastKnot>,
    /// The cubic predictor's miss at a (when a was predicted from `prev`'s cubic): carried
    /// over to the next prediction as Newton's start.
    last_miss: Option<PredictorMiss>,
    /// The event functions at knot b, once evaluated (keyed by b's time): b becomes the next
    /// a, whose values the next knot's check needs again.
    g_b: Option<(f64, [f64; NE])>,
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    /// In air; `ignore` is an obstacle just detached from (zero force, touching) that does not
    /// count as penetrated until the whisker has cleared it once.
    Free {
        next_check: f64,
        last_clear: f64,
        ignore: Option<usize>,
    },
    Contact(ContactState),
}

/// Most steps in one kernel call of [`WhiskerSim::contact_runs`].
const CONTACT_RUN: usize = 64;

/// One whisker's simulation state.
#[derive(Debug, Clone)]
pub struct WhiskerSim {
    setup: WhiskerSetup,
    params: SimParams,
    l: f64,
    sigma_tip: f64,
    curvature_red: f64,
    rest: RestPolyline,
    world: Vec<V2>,
    deflected: Vec<V2>,
    bank: Arc<ModeBank>,
    free: Arc<FreeModes>,
    basis: ModeBasis,
    next_basis: ModeBasis,
    propagator: Propagator,
    proj: ShapeProjections,
    /// The drift-ladder node the basis sits on (pinned or clamped), if it does.
    node: Option<usize>,
    /// This whisker's step coefficients at the pinned and the clamped ladder's nodes.
    node_rows: [NodeRows; 2],
    /// The basis changes it met, with what they derive from the two bases alone.
    basis_changes: BasisChanges,
    state: ModalState,
    scratch: ModalState,
    overlap: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    phase: Phase,
    flags: u32,
    events: u32,
    diagnostics: Vec<Diagnostic>,
    /// Time [s] of the last friction transition and how many fell at that instant (see
    /// `friction_chatters`).
    friction_switches: (f64, u8),
    t_now: f64,
    started: bool,
    second: bool,
    /// f1 of the previous step is the forcing at this step's start (nothing changed since).
    f_valid: bool,
    /// The last base state computed, with its time (the scene does not change within a step).
    base_cache: std::cell::Cell<Option<(f64, BaseState)>>,
    /// The drive state at the current step's end, from the [`Tick`].
    drive_end: (f64, DriveState),
    /// The drive at the current step's start (a step after a knot or an event forces the
    /// modes from there).
    drive_start: (f64, DriveState),
    /// Base point of a base at rest, with the pose it was computed for.
    static_base: std::cell::Cell<Option<StaticBase>>,
    /// Scratch of [`Self::contact_runs`]: per step of a run, the accelerations its kernel
    /// reads (a field, not a local: not zeroed again at every run).
    run_accel: [[f64; 3]; CONTACT_RUN],
    /// The last interpolation of the track, keyed by (t, t_a, t_b).
    interp_cache: std::cell::Cell<Option<InterpCache>>,
    /// The cubics of the current stretch, keyed by (t_a, t_b); cleared with `interp_cache`.
    cubics: Option<StepCubics>,
    /// The equilibrium the whisker was released from (a landing starts from it): obstacle,
    /// unknowns, and the whisker's tangent angle at the contact [rad].
    released: Option<(usize, Unknowns, f64)>,
    /// Solves remembered for the same problem met again (interior mutability: solving is
    /// logically pure).
    recall: std::cell::RefCell<recall::Recall>,
}

/// Base point of a base at rest, keyed by the pose (position [m], angle [rad]) it was computed for.
type StaticBase = (([f64; 2], f64), V2);

/// A track interpolation keyed by (t, t_a, t_b) [s].
type InterpCache = ((f64, f64, f64), Interp);

/// Kinematics of the base at one instant.
#[derive(Debug, Clone, Copy)]
struct BaseState {
    position: V2,
    velocity: V2,
    accel: V2,
    angle: f64,
    rate: f64,
    angular_accel: f64,
}

impl WhiskerSim {
    /// A whisker at rest at t = 0 (free, no motion yet).
    pub fn new(setup: WhiskerSetup, params: SimParams, bank: Arc<ModeBank>) -> Self {
        let l = setup.whisker.cone_length_m();
        let sigma_tip = 1.0 - setup.whisker.s_tip();
        let free = bank.free_for(setup.whisker.s_tip());
        let n = params.modes;
        let rest = RestPolyline::new(setup.curvature_per_m, setup.whisker.params().length_m, 96);
        let mut sim = Self {
            curvature_red: setup.curvature_per_m * l,
            world: Vec::with_capacity(rest.points.len()),
            deflected: Vec::with_capacity(statics::RUNTIME_STEPS + 2),
            rest,
            l,
            sigma_tip,
            basis: ModeBasis::with_capacity(TipCondition::Free, n),
            next_basis: ModeBasis::with_capacity(TipCondition::Free, n),
            propagator: Propagator::new(),
            proj: ShapeProjections::with_capacity(n),
            node: None,
            node_rows: [&bank.pinned_ladder, &bank.clamped_ladder]
                .map(|l| NodeRows::new(l.nodes(), 8 * l.modes())),
            basis_changes: BasisChanges::new(params.recall_basis_changes, n),
            state: ModalState::zeros(n),
            scratch: ModalState::zeros(n),
            overlap: vec![0.0; n * n],
            f0: vec![0.0; n],
            f1: vec![0.0; n],
            phase: Phase::Free {
                next_check: 0.0,
                last_clear: 0.0,
                ignore: None,
            },
            flags: 0,
            events: 0,
            diagnostics: Vec::with_capacity(16),
            friction_switches: (f64::NAN, 0),
            t_now: 0.0,
            started: false,
            second: false,
            f_valid: false,
            base_cache: std::cell::Cell::new(None),
            drive_end: (f64::NAN, DriveState::default()),
            drive_start: (f64::NAN, DriveState::default()),
            static_base: std::cell::Cell::new(None),
            run_accel: [[0.0; 3]; CONTACT_RUN],
            interp_cache: std::cell::Cell::new(None),
            cubics: None,
            released: None,
            recall: std::cell::RefCell::new(recall::Recall::with_capacity(
                params.recall_equilibria,
            )),
            bank,
            free,
            setup,
            params,
        };
        sim.set_free_basis();
        sim
    }

    /// Equilibria recalled, and solved, so far (see [`SimParams::recall_equilibria`]).
    pub fn recall_counts(&self) -> (u64, u64) {
        self.recall.borrow().counts()
    }

    /// Basis changes whose basis-only parts were recalled, and derived, so far.
    pub fn basis_change_counts(&self) -> (u64, u64) {
        self.basis_changes.counts()
    }

    /// The setup.
    pub fn setup(&self) -> &WhiskerSetup {
        &self.setup
    }

    /// Takes the diagnostics gathered so far (failed solves, landings not found, event loops).
    pub fn take_diagnostics(&mut self, out: &mut Vec<Diagnostic>) {
        out.append(&mut self.diagnostics);
    }

    /// The current modal state (for tests).
    pub fn modal_state(&self) -> &ModalState {
        &self.state
    }

    /// The quasi-static shape of the whisker at time `t` (within the current step) as a
    /// polyline from base to tip in the world [m]: the rest shape when free, the equilibrium
    /// up to the contact and its straight continuation beyond when in contact. For plots; it
    /// allocates.
    pub fn profile(&self, scene: &Scene, t: f64) -> Vec<V2> {
        let b = self.base_state(scene, t);
        let mut out = Vec::new();
        match &self.phase {
            Phase::Free { .. } => self.rest.placed(b.position, b.angle, &mut out),
            Phase::Contact(st) => {
                let ip = hermite(&st.a, &st.b, t);
                let clamp = self.clamp_at(&b);
                let x = unknowns_of(&ip.v);
                let sigma_end = if st.a.spec.at == WhiskerPoint::Tip {
                    self.sigma_tip
                } else {
                    x.sigma
                };
                let shot = statics::shooting::Shot {
                    base: clamp.base,
                    angle: clamp.angle,
                    curvature: clamp.curvature,
                    m0: x.m0,
                    force: x.force,
                    sigma_end,
                };
                let l = self.l;
                let end = statics::shooting::integrate_profile(&shot, 64, |_, y| {
                    out.push([y[0] * l, y[1] * l])
                });
                let beyond = (self.sigma_tip - sigma_end) * l;
                if beyond > 0.0 {
                    let last = *out.last().expect("a profile");
                    out.push([
                        last[0] + beyond * end[2].cos(),
                        last[1] + beyond * end[2].sin(),
                    ]);
                }
            }
        }
        out
    }

    fn base_state(&self, scene: &Scene, t: f64) -> BaseState {
        if let Some((tc, b)) = self.base_cache.get() {
            if tc == t {
                return b;
            }
        }
        let p = if scene.base.is_still() {
            // A base at rest: the whisker's base point is fixed (cached with its pose).
            match self.static_base.get() {
                Some((pose, pos)) if pose == (scene.base.position, scene.base.heading) => {
                    crate::model::drive::PointMotion {
                        position: pos,
                        heading: scene.base.heading,
                        ..Default::default()
                    }
                }
                _ => {
                    let p = scene.base.point(self.setup.base_offset_m, t);
                    self.static_base.set(Some((
                        (scene.base.position, scene.base.heading),
                        p.position,
                    )));
                    p
                }
            }
        } else {
            scene.base.point(self.setup.base_offset_m, t)
        };
        let d = if t == self.drive_end.0 {
            self.drive_end.1
        } else if t == self.drive_start.0 {
            self.drive_start.1
        } else {
            scene.drive_state(t)
        };
        let b = Self::compose(&p, &d, self.setup.rest_angle_rad);
        self.base_cache.set(Some((t, b)));
        b
    }

    /// Base kinematics from a base motion and a drive state (uncached).
    fn base_from(&self, base: &BaseMotion, d: DriveState, t: f64) -> BaseState {
        let p = base.point(self.setup.base_offset_m, t);
        Self::compose(&p, &d, self.setup.rest_angle_rad)
    }

    fn compose(p: &crate::model::drive::PointMotion, d: &DriveState, rest: f64) -> BaseState {
        BaseState {
            position: p.position,
            velocity: p.velocity,
            accel: p.accel,
            angle: p.heading + rest + d.angle,
            rate: p.heading_rate + d.rate,
            angular_accel: d.accel,
        }
    }

    /// The track interpolated at t (cached: the forcing, the outputs and the drift check of a
    /// step all read it at the step's end).
    fn interp(&self, st: &ContactState, t: f64) -> Interp {
        let key = (t, st.a.t, st.b.t);
        if let Some((k, ip)) = self.interp_cache.get() {
            if k == key {
                return ip;
            }
        }
        let ip = hermite(&st.a, &st.b, t);
        self.interp_cache.set(Some((key, ip)));
        ip
    }

    /// The cubics of the current stretch of the track (computed once per stretch), or None
    /// when free.
    #[inline]
    fn step_cubics(&mut self) -> Option<&StepCubics> {
        let Phase::Contact(st) = &self.phase else {
            return None;
        };
        let key = (st.a.t, st.b.t);
        if self.cubics.as_ref().is_none_or(|c| c.key != key) {
            self.cubics = Some(StepCubics::between(&st.a, &st.b));
        }
        self.cubics.as_ref()
    }

    fn clamp_at(&self, b: &BaseState) -> Clamp {
        Clamp {
            base: [b.position[0] / self.l, b.position[1] / self.l],
            angle: b.angle,
            curvature: self.curvature_red,
            sigma_tip: self.sigma_tip,
        }
    }

    fn motion_at(&self, b: &BaseState, obstacle: usize, scene: &Scene) -> Motion {
        let v = scene.obstacles[obstacle].velocity;
        Motion {
            base_velocity: [b.velocity[0] / self.l, b.velocity[1] / self.l],
            angle_rate: b.rate,
            surface_velocity: [v[0] / self.l, v[1] / self.l],
        }
    }

    fn surface_at(&self, obstacle: &Obstacle, feature: Feature, t: f64) -> Surface {
        let l = self.l;
        match feature {
            Feature::Vertex(i) => {
                let p = obstacle.vertex(i, t);
                Surface::Point {
                    p: [p[0] / l, p[1] / l],
                }
            }
            Feature::Face(i) | Feature::TipFace(i) => {
                let (a, d, n, _) = obstacle.face(i, t);
                Surface::Line {
                    p: [a[0] / l, a[1] / l],
                    d,
                    n,
                }
            }
            Feature::Circle | Feature::TipCircle => match &obstacle.shape {
                Shape::Circle { center, radius } => {
                    let c = add(*center, obstacle.offset(t));
                    Surface::Circle {
                        c: [c[0] / l, c[1] / l],
                        r: radius / l,
                    }
                }
                _ => unreachable!("circle features belong to circles"),
            },
        }
    }

    // ---- bases ---------------------------------------------------------------------------

    fn set_free_basis(&mut self) {
        let src = &self.free.basis;
        copy_basis(src, &mut self.basis);
        self.finish_basis();
    }

    fn finish_basis(&mut self) {
        let (k_s, zeta) = (self.setup.whisker.k_s(), self.setup.whisker.damping_ratio());
        self.propagator
            .prepare(&self.basis, k_s, zeta, self.params.dt);
        let b = Self::basis_ref_of(&self.free, &self.basis);
        self.proj.compute(b);
    }

    fn basis_ref(&self) -> BasisRef<'_> {
        Self::basis_ref_of(&self.free, &self.basis)
    }

    /// `basis` with the free modes' exact form and grid when it is the free basis.
    fn basis_ref_of<'a>(free: &'a FreeModes, basis: &'a ModeBasis) -> BasisRef<'a> {
        if basis.condition == TipCondition::Free {
            BasisRef::gridded(basis, &free.exact.modes[..basis.len()], &free.grid)
        } else {
            BasisRef::table(basis)
        }
    }

    /// Changes the modal basis to `cond` at `eps` with the quasi-static jump `jump`.
    /// What depends on the two bases alone (the new basis, the overlap, the step coefficients
    /// and the projections) is read from [`BasisChanges`] when this change was met before.
    fn change_basis(&mut self, cond: TipCondition, eps: f64, jump: &QsJump) {
        self.node = None;
        let n = self.params.modes;
        let key = ChangeKey::new(&self.basis, cond, eps);
        let known = self.basis_changes.find(key);
        match (known, cond) {
            (Some(i), _) => self.basis_changes.basis_into(i, &mut self.next_basis),
            (None, TipCondition::Free) => copy_basis(&self.free.basis, &mut self.next_basis),
            (None, TipCondition::Pinned) => {
                self.bank.pinned.basis_into(eps, n, &mut self.next_basis)
            }
            (None, TipCondition::Clamped) => {
                self.bank.clamped.basis_into(eps, n, &mut self.next_basis)
            }
        }
        let (lo, hi) = self.bank.pinned.range();
        if cond != TipCondition::Free && !(lo..=hi).contains(&eps) {
            self.flags |= flag::OUTSIDE_TABLE;
        }
        {
            let old = Self::basis_ref_of(&self.free, &self.basis);
            let new = Self::basis_ref_of(&self.free, &self.next_basis);
            match known {
                Some(i) => reproject_with(
                    old.basis.len(),
                    new,
                    &self.state,
                    jump,
                    &mut self.scratch,
                    self.basis_changes.overlap(i),
                ),
                None => reproject(
                    old,
                    new,
                    &self.state,
                    jump,
                    &mut self.scratch,
                    &mut self.overlap,
                ),
            }
        }
        std::mem::swap(&mut self.state, &mut self.scratch);
        std::mem::swap(&mut self.basis, &mut self.next_basis);
        match known {
            Some(i) => {
                self.propagator
                    .load(self.basis_changes.rows(i), n, self.params.dt);
                self.basis_changes.projections_into(i, &mut self.proj);
            }
            None => {
                self.finish_basis();
                let nn = self.basis.len() * self.next_basis.len();
                self.basis_changes.store(
                    key,
                    &self.basis,
                    &self.overlap[..nn.min(self.overlap.len())],
                    self.propagator.rows(),
                    &self.proj,
                );
            }
        }
        self.f_valid = false;
    }

    // ---- quasi-static field ----------------------------------------------------------------

    /// U_qs and U̇_qs (base frame, small-angle shapes on the current basis) from interpolated
    /// track quantities.
    fn qs_profiles(&self, v: &[f64; NQ], d: &[f64; NQ]) -> (QsProfile, QsProfile) {
        let eps = self.basis.eps;
        let [m1_d, m1_a] = self.proj.m1;
        let clamped = self.basis.condition == TipCondition::Clamped;
        let (a, ad) = if clamped {
            (v[Q_A], d[Q_A])
        } else {
            (0.0, 0.0)
        };
        // κ_red = −(d·φ_d''(1) + a·φ_a''(1)) = −m₀
        let dd = (v[Q_M0] - a * m1_a) / m1_d;
        let ddot = (d[Q_M0] - ad * m1_a) / m1_d;
        let u = self.proj.phi_d.combine(dd, &self.proj.phi_a, a);
        let ud = self.proj.phi_d.combine(ddot, &self.proj.phi_a, ad);
        (
            QsProfile::with_contact(eps, u),
            QsProfile::with_contact(eps, ud),
        )
    }

    /// The shooting problem of knot `k`'s equilibrium, from the base to the contact (the tip
    /// for a tip contact).
    fn knot_shot(&self, k: &Knot) -> statics::shooting::Shot {
        statics::shooting::Shot {
            base: k.clamp.base,
            angle: k.clamp.angle,
            curvature: k.clamp.curvature,
            m0: k.sol.x.m0,
            force: k.sol.x.force,
            sigma_end: if k.spec.at == WhiskerPoint::Tip {
                self.sigma_tip
            } else {
                k.sol.x.sigma
            },
        }
    }

    fn knot_qs(&self, k: &Knot) -> (QsProfile, QsProfile) {
        self.qs_profiles(&k.q, &k.qd)
    }

    // ---- statics ------------------------------------------------------------------------

    fn solve_knot(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        self.solve_knot_from(scene, obstacle, feature, spec_base, t, warm, false)
    }

    /// A knot continued along the track from a prediction (at most
    /// [`statics::CONTINUATION_ITERATIONS`] Newton iterations).
    #[allow(clippy::too_many_arguments)]
    fn continue_knot(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        self.solve_knot_from(scene, obstacle, feature, spec_base, t, warm, true)
    }

    #[allow(clippy::too_many_arguments)]
    fn solve_knot_from(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        spec_base: &ContactSpec,
        t: f64,
        warm: Unknowns,
        continued: bool,
    ) -> Result<Knot, StaticsError> {
        let b = self.base_state(scene, t);
        let clamp = self.clamp_at(&b);
        let mut spec = *spec_base;
        spec.surface = self.surface_at(&scene.obstacles[obstacle], feature, t);
        let motion = self.motion_at(&b, obstacle, scene);
        let k = {
            let mut recall = self.recall.borrow_mut();
            let (sol, rates) = recall.solve_with_rates(&clamp, &spec, warm, continued, &motion)?;
            self.pack(t, clamp, spec, &sol, rates, &b)
        };
        // A knot must be usable for interpolation: finite, and with rates that a quasi-static
        // description can follow (a knot beyond that counts as the end of the branch).
        let bound = 10.0 / self.setup.whisker.k_s();
        if k.q.iter().chain(k.qd.iter()).any(|v| !v.is_finite())
            || k.rates.sigma.abs() > bound
            || k.qd[Q_M0].abs() > bound
            || k.sol.end.max_deflection > MAX_DEFLECTION_RAD
        {
            return Err(StaticsError::Singular {
                contact: spec,
                at: k.sol.x,
            });
        }
        // The contact point must lie on the surface element (faces are finite).
        if let Feature::Face(f) | Feature::TipFace(f) = feature {
            let (a, d, _, len) = scene.obstacles[obstacle].face(f, t);
            let rc = [k.q[Q_X] * self.l, k.q[Q_Y] * self.l];
            let lam = (rc[0] - a[0]) * d[0] + (rc[1] - a[1]) * d[1];
            let slack = 0.05 * len.min(self.l);
            if len.is_finite() && !(-slack..=len + slack).contains(&lam) {
                return Err(StaticsError::OffWhisker {
                    sigma: lam / len,
                    sigma_tip: 1.0,
                });
            }
        }
        Ok(k)
    }

    fn pack(
        &self,
        t: f64,
        clamp: Clamp,
        spec: ContactSpec,
        sol: &Solution,
        rates: statics::Rates,
        b: &BaseState,
    ) -> Knot {
        let sigma = if spec.at == WhiskerPoint::Tip {
            clamp.sigma_tip
        } else {
            sol.x.sigma
        };
        let phi = sol.end.rest_angle;
        let c_int = 2.0 * clamp.curvature * sol.rest_cos.powi(3);
        let a = -(sol.end.y[2] - clamp.angle - phi);
        let ad = -(rates.end[2] - b.rate - c_int * rates.sigma);
        let mut q = [0.0; NQ];
        let mut qd = [0.0; NQ];
        q[Q_M0] = sol.x.m0;
        qd[Q_M0] = rates.m0;
        q[Q_SIGMA] = sigma;
        qd[Q_SIGMA] = rates.sigma;
        q[Q_FX] = sol.x.force[0];
        q[Q_FY] = sol.x.force[1];
        qd[Q_FX] = rates.force[0];
        qd[Q_FY] = rates.force[1];
        q[Q_X] = sol.end.y[0];
        q[Q_Y] = sol.end.y[1];
        qd[Q_X] = rates.end[0];
        qd[Q_Y] = rates.end[1];
        q[Q_A] = a;
        qd[Q_A] = ad;
        q[Q_N] = sol.normal;
        qd[Q_N] = rates.normal;
        Knot {
            t,
            clamp,
            spec,
            sol: KnotSolution::from(sol),
            rates,
            q,
            qd,
        }
    }

    // ---- stepping -----------------------------------------------------------------------

    /// Advances the whisker over `[t0, t1]` (one physics step) and writes the base signals at
    /// `t1` into `out`. No allocation.
    pub fn step(&mut self, scene: &Scene, tick: &Tick, out: &mut WhiskerSample) {
        self.advance(scene, tick);
        self.sample(scene, tick.t1, out);
    }

    /// The base signals now (after the last step, at its end `t` [s]) into `out`, as
    /// [`Self::step`] writes them after that step — but without the flags and events of the
    /// step itself when it was taken by [`Self::whole_steps_quiet`] (which returns those: the
    /// caller merges them). No allocation.
    pub fn sample_after_quiet(&mut self, scene: &Scene, t: f64, out: &mut WhiskerSample) {
        self.sample(scene, t, out);
    }

    /// [`Self::step`] without the sample, for the ticks between two published ones: returns
    /// the step's events and flags, as the sample would carry them.
    pub fn step_quiet(&mut self, scene: &Scene, tick: &Tick) -> (u32, u32) {
        self.advance(scene, tick);
        if self.second && matches!(self.phase, Phase::Contact(_)) {
            self.flags |= flag::SECOND_CONTACT;
        }
        let flags = self.flags;
        self.flags &= !flag::TRANSIENT;
        (self.events, flags)
    }

    /// [`Self::step_quiet`] through the leading `ticks` that are whole steps — no breakpoint
    /// due (no contact check, knot or drive kink), the common case — with what is the same
    /// for all of them read once. Returns how many ticks it advanced and their flags (such a
    /// step has no events); the caller takes the next tick with [`Self::step_quiet`]. Each
    /// step does the operations `step_quiet` would, in the same order: the same results, bit
    /// for bit. No allocation.
    pub fn whole_steps_quiet(&mut self, scene: &Scene, ticks: &[Tick]) -> (usize, u32) {
        if !self.started {
            return (0, 0);
        }
        // What `whole_step` checks, but the step's times: neither a whole step nor a drift
        // changes the phase or the next breakpoint.
        let (clear_until, drifts) = match &self.phase {
            Phase::Free { next_check, .. } => (*next_check, false),
            Phase::Contact(st) => (st.b.t, st.pending.is_none()),
        };
        let second = if self.second && matches!(self.phase, Phase::Contact(_)) {
            flag::SECOND_CONTACT
        } else {
            0
        };
        // The drive at each step's end is set below, before the step (it is the tick's).
        let turning_only = matches!(self.phase, Phase::Free { .. }) && scene.base.is_still();
        let dt = self.params.dt;
        let mut flags = 0;
        let mut done = 0;
        let whole = |tick: &Tick| tick.is_whole(dt) && clear_until > tick.t1;
        if turning_only && self.f_valid {
            // Free with the base at rest: the run's steps in one kernel, one θ̈ per step (what
            // the loop below does step by step; no drift, no second contact when free).
            let run = ticks.iter().take_while(|t| whole(t)).count();
            if let Some(last) = ticks[..run].last() {
                let mut accel = [0.0; 64];
                for chunk in ticks[..run].chunks(accel.len()) {
                    for (a, t) in accel.iter_mut().zip(chunk) {
                        *a = t.drive_end.accel;
                    }
                    self.propagator.step_turning_run(
                        &mut self.state,
                        &mut self.f0,
                        &mut self.f1,
                        &self.proj.rotation,
                        &accel[..chunk.len()],
                    );
                }
                self.base_cache.set(None);
                self.drive_end = (last.t1, last.drive_end);
                self.t_now = last.t1;
                flags = self.flags;
                self.flags &= !flag::TRANSIENT;
                done = run;
            }
        }
        if !turning_only && matches!(self.phase, Phase::Contact(_)) && scene.base.is_still() {
            done = self.contact_runs(scene, ticks, &whole, drifts, second, &mut flags);
        }
        for tick in &ticks[done..] {
            let t1 = tick.t1;
            if !(whole(tick) && self.f_valid) {
                break;
            }
            // As `advance`, but for what no whole step reads, set once after the run: the
            // drive at the step's start (a whole step evaluates at t1 only, and an earlier
            // step's start time never equals it) and the events (none).
            self.base_cache.set(None);
            self.drive_end = (t1, tick.drive_end);
            self.whole_step_body(scene, t1, turning_only);
            self.t_now = t1;
            if drifts {
                self.maybe_drift_after_step(scene, t1);
            }
            // As `step_quiet`.
            self.flags |= second;
            flags |= self.flags;
            self.flags &= !flag::TRANSIENT;
            done += 1;
        }
        if let Some(last) = ticks[..done].last() {
            self.events = 0;
            self.drive_start = (last.t0, last.drive_start);
        }
        (done, flags)
    }

    /// [`Self::whole_steps_quiet`] in contact with the base at rest: the leading whole steps
    /// whose forcing the fused contact kernel takes, in runs of one kernel each, a run ending
    /// at the step after which the basis drifts (the drift is taken there, as after a single
    /// step). Per step the same accelerations as `forcing_accels` and the same drift check as
    /// `maybe_drift`, from the same cubics. Returns how many ticks it advanced.
    fn contact_runs(
        &mut self,
        scene: &Scene,
        ticks: &[Tick],
        whole: &impl Fn(&Tick) -> bool,
        drifts: bool,
        second: u32,
        flags: &mut u32,
    ) -> usize {
        // The stretch of the track, its tip condition and the tolerances hold for the whole
        // call (a run ends at a drift, which moves the basis only, or where `whole` fails).
        let Some(c) = self.step_cubics().copied() else {
            return 0;
        };
        let cond = self.basis.condition;
        let clamped = cond == TipCondition::Clamped;
        let tol = self.params.drift_tolerance;
        let drift_here = drifts && cond != TipCondition::Free;
        let mut done = 0;
        loop {
            if !self.f_valid {
                return done;
            }
            let [m1_d, m1_a] = self.proj.m1;
            let eps_basis = self.basis.eps;
            let (mut k, mut drift_after) = (0, false);
            for tick in ticks[done..].iter().take(CONTACT_RUN) {
                if !whole(tick) {
                    break;
                }
                let t1 = tick.t1;
                let dd_m0 = c.m0.second(t1);
                let ar = if clamped { c.a.second(t1) } else { 0.0 };
                let ddd = (dd_m0 - ar * m1_a) / m1_d;
                if !(ddd != 0.0 || ar != 0.0) {
                    // Not the fused kernel's case: left to the step-by-step loop.
                    break;
                }
                self.run_accel[k] = [tick.drive_end.accel, ddd, ar];
                k += 1;
                let eps = 1.0 - c.sigma.value(t1);
                if drift_here && (eps - eps_basis).abs() > tol && self.drift_changes(cond, eps) {
                    drift_after = true;
                    break;
                }
            }
            let Some(last) = ticks[done..done + k].last() else {
                return done;
            };
            let p = &self.proj;
            self.propagator.step_contact_run(
                &mut self.state,
                &mut self.f0,
                &mut self.f1,
                [&p.rotation, &p.disp, &p.slope],
                &self.run_accel[..k],
            );
            self.base_cache.set(None);
            self.drive_end = (last.t1, last.drive_end);
            self.t_now = last.t1;
            if drift_after {
                self.maybe_drift_after_step(scene, last.t1);
            }
            self.flags |= second;
            *flags |= self.flags;
            self.flags &= !flag::TRANSIENT;
            done += k;
            if !(drift_after || k == CONTACT_RUN) {
                return done;
            }
        }
    }

    fn advance(&mut self, scene: &Scene, tick: &Tick) {
        let (t0, t1) = (tick.t0, tick.t1);
        self.events = 0;
        // The scene is fixed within a step, not across steps (commands may change it).
        self.base_cache.set(None);
        self.drive_end = (t1, tick.drive_end);
        self.drive_start = (t0, tick.drive_start);
        if !self.started {
            self.start(scene, t0);
        }
        if !(tick.smooth && self.whole_step(scene, t0, t1)) {
            self.advance_by_breakpoints(scene, t0, t1);
            self.renew_forcing(scene, t1);
        }
        self.t_now = t1;
        if let Phase::Contact(st) = &self.phase {
            if st.pending.is_none() {
                self.maybe_drift_after_step(scene, t1);
            }
        }
    }

    /// The first step: the drive and the base's twist start at t = 0 from rest, a velocity
    /// jump of the base frame.
    #[cold]
    #[inline(never)]
    fn start(&mut self, scene: &Scene, t0: f64) {
        self.started = true;
        let b = self.base_state(scene, t0);
        let (s, c) = b.angle.sin_cos();
        let v_perp = (-s * b.velocity[0] + c * b.velocity[1]) / self.l;
        for i in 0..self.basis.len() {
            self.state.qd[i] -= b.rate * self.proj.rotation[i] + v_perp * self.proj.translation[i];
        }
    }

    /// [`Self::advance`] through the step's breakpoints (kinks, contacts, knots).
    #[inline(never)]
    fn advance_by_breakpoints(&mut self, scene: &Scene, t0: f64, t1: f64) {
        let mut t = t0;
        for _ in 0..MAX_BREAKPOINTS_PER_STEP {
            if t >= t1 {
                return;
            }
            let (tb, action) = self.next_breakpoint(scene, t, t1);
            self.advance_modal(scene, t, tb);
            t = tb;
            match action {
                Action::None => {}
                Action::Kink(dr) => self.apply_kink(scene, t, dr),
                Action::Contact(o, touch) => self.begin_contact(scene, t, o, touch),
                Action::Knot => self.advance_track(scene),
            }
        }
        if t < t1 {
            // Events that keep re-firing at one instant: a contact the model cannot follow.
            // Reported and released (it stays free until it moves on), and the step completed.
            self.fail_with(scene, t, Problem::EventLoop);
            self.advance_modal(scene, t, t1);
        }
    }

    /// The common step, taken whole: no contact check due (free) or no knot (in contact)
    /// before `t1` — a knot at `t1` itself is reached at the step's end — a whole physics step
    /// (the caller checks that no drive kink lies inside it). Returns false (and does nothing)
    /// otherwise. The same operations as the general path, without its breakpoint search.
    #[inline]
    fn whole_step(&mut self, scene: &Scene, t0: f64, t1: f64) -> bool {
        let (clear, knot_at_end) = match &self.phase {
            Phase::Free { next_check, .. } => (*next_check > t1, false),
            Phase::Contact(st) => (st.b.t > t1, st.b.t == t1),
        };
        if !(clear || knot_at_end)
            || !self.f_valid
            || (t1 - t0 - self.params.dt).abs() > 1e-9 * self.params.dt
        {
            return false;
        }
        let turning_only = matches!(self.phase, Phase::Free { .. })
            && scene.base.is_still()
            && t1 == self.drive_end.0;
        self.whole_step_body(scene, t1, turning_only);
        if knot_at_end {
            // As the general path at its knot breakpoint, then at the step's end.
            self.advance_track(scene);
            self.renew_forcing(scene, t1);
        }
        true
    }

    /// [`Self::whole_step`] once its conditions hold; `turning_only`: free, with the base at
    /// rest and the step's end drive at hand.
    #[inline(always)]
    fn whole_step_body(&mut self, scene: &Scene, t1: f64, turning_only: bool) {
        std::mem::swap(&mut self.f0, &mut self.f1);
        if turning_only {
            // In air with the base at rest: the forcing is the turning frame's alone (what
            // `forcing` computes then), fused into the step.
            let theta_dd = self.drive_end.1.accel;
            self.propagator.step_turning(
                &mut self.state,
                &self.f0,
                &mut self.f1,
                &self.proj.rotation,
                theta_dd,
            );
        } else {
            let (a_perp, accel) = self.forcing_accels(scene, t1);
            if a_perp == 0.0 && (accel[1] != 0.0 || accel[2] != 0.0) {
                // A base at rest in contact: the forcing fused into the step (what `forcing`
                // computes then).
                let p = &self.proj;
                self.propagator.step_contact(
                    &mut self.state,
                    &self.f0,
                    &mut self.f1,
                    [&p.rotation, &p.disp, &p.slope],
                    accel,
                );
            } else {
                self.forcing_from(a_perp, accel, false);
                self.propagator.step(&mut self.state, &self.f0, &self.f1);
            }
        }
    }

    fn next_breakpoint(&mut self, scene: &Scene, t: f64, t1: f64) -> (f64, Action) {
        // Drive rate jumps.
        let mut best = (t1, Action::None);
        scene.drive.kinks(t, t1, |tk, dr| {
            // A kink exactly at t1 belongs to this step (the next one looks after t1 only).
            if tk > t && (tk < best.0 || (tk == best.0 && matches!(best.1, Action::None))) {
                best = (tk, Action::Kink(dr));
            }
        });
        match self.phase {
            Phase::Free { .. } => {
                if let Some((tc, o, touch)) = self.detect_contact(scene, t, best.0) {
                    if tc < best.0 || matches!(best.1, Action::None) {
                        best = (tc, Action::Contact(o, touch));
                    }
                }
            }
            Phase::Contact(st) => {
                if st.b.t <= best.0 && (st.b.t < best.0 || matches!(best.1, Action::None)) {
                    best = (st.b.t.max(t), Action::Knot);
                }
            }
        }
        best
    }

    /// Advances the modal state from `ta` to `tb` within one step, with forcing linear in time.
    fn advance_modal(&mut self, scene: &Scene, ta: f64, tb: f64) {
        let h = tb - ta;
        if h <= 0.0 {
            return;
        }
        if self.f_valid {
            std::mem::swap(&mut self.f0, &mut self.f1);
        } else {
            self.forcing(scene, ta, true);
        }
        self.forcing(scene, tb, false);
        self.f_valid = true;
        let n = self.basis.len();
        // A whole step (t1 − t0 differs from dt by rounding: ~1e-16·t, which outgrows 1e-12·dt
        // after a fraction of a second) uses the precomputed propagator.
        if (h - self.params.dt).abs() <= 1e-9 * self.params.dt {
            self.propagator.step(&mut self.state, &self.f0, &self.f1);
        } else {
            let (k_s, zeta) = (self.setup.whisker.k_s(), self.setup.whisker.damping_ratio());
            let avx = self.propagator.avx();
            // Eight modes' coefficients at a time (their series four at a time).
            for start in (0..n).step_by(8) {
                let m = (n - start).min(8);
                let mut omega = [0.0; 8];
                for (w, kappa) in omega.iter_mut().zip(&self.basis.kappa[start..start + m]) {
                    *w = kappa / k_s;
                }
                let mut coeffs = [StepCoeffs::default(); 8];
                StepCoeffs::new_many(&omega[..m], zeta, h, &mut coeffs[..m], avx);
                for (j, c) in coeffs[..m].iter().enumerate() {
                    let i = start + j;
                    (self.state.q[i], self.state.qd[i]) =
                        c.apply(self.state.q[i], self.state.qd[i], self.f0[i], self.f1[i]);
                }
            }
        }
    }

    /// The accelerations that force the modes at t: of the base perpendicular to the whisker
    /// (reduced, per s²), the base's turning θ̈ [rad/s²], and in contact the contact's
    /// quasi-static displacement and slope (reduced, per s²).
    #[inline(always)]
    fn forcing_accels(&mut self, scene: &Scene, t: f64) -> (f64, [f64; 3]) {
        let at_rest = scene.base.is_still();
        let (a_perp, theta_dd) = if at_rest && t == self.drive_end.0 {
            // A base at rest, at the step's end: the drive's acceleration alone (what the
            // base state would give), without composing the base state.
            (0.0, self.drive_end.1.accel)
        } else if at_rest && t == self.drive_start.0 {
            // The same at the step's start (the step after a knot or an event).
            (0.0, self.drive_start.1.accel)
        } else {
            let b = self.base_state(scene, t);
            let a_perp = if b.accel == [0.0, 0.0] {
                0.0
            } else {
                let (s, c) = b.angle.sin_cos();
                (-s * b.accel[0] + c * b.accel[1]) / self.l
            };
            (a_perp, b.angular_accel)
        };
        let (mut ddd, mut add) = (0.0, 0.0);
        let clamped = self.basis.condition == TipCondition::Clamped;
        let [m1_d, m1_a] = self.proj.m1;
        if let Some(c) = self.step_cubics() {
            // Only the two accelerations are needed here (not the whole interpolant); the
            // same cubics whether or not the step is sampled.
            let dd_m0 = c.m0.second(t);
            let ar = if clamped { c.a.second(t) } else { 0.0 };
            ddd = (dd_m0 - ar * m1_a) / m1_d;
            add = ar;
        }
        (a_perp, [theta_dd, ddd, add])
    }

    /// Modal forcing `f_i(t) = −∫s²(a_frame + Ü_qs)V_i` into f0 (`start`) or f1.
    fn forcing(&mut self, scene: &Scene, t: f64, start: bool) {
        let (a_perp, accel) = self.forcing_accels(scene, t);
        self.forcing_from(a_perp, accel, start);
    }

    /// [`Self::forcing`] from its accelerations (as [`Self::forcing_accels`] gives them).
    fn forcing_from(&mut self, a_perp: f64, [theta_dd, ddd, add]: [f64; 3], start: bool) {
        let n = self.basis.len();
        let p = &self.proj;
        let out = if start { &mut self.f0 } else { &mut self.f1 };
        if a_perp == 0.0 && ddd == 0.0 && add == 0.0 {
            // In air with the base at rest (the common case): the turning frame only.
            for (o, ro) in out[..n].iter_mut().zip(&p.rotation[..n]) {
                *o = -(theta_dd * ro);
            }
            return;
        }
        let (ro, di, sl) = (&p.rotation[..n], &p.disp[..n], &p.slope[..n]);
        let out = &mut out[..n];
        if a_perp == 0.0 {
            // A base at rest in contact: no translation term.
            for i in 0..n {
                out[i] = -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
            }
            return;
        }
        let tr = &p.translation[..n];
        for i in 0..n {
            out[i] = -(a_perp * tr[i] + theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
        }
    }

    /// A jump `dr` of the drive rate at t: the frame's impulse, and in contact the jump of the
    /// quasi-static velocity (the track restarts at t).
    #[inline(never)]
    fn apply_kink(&mut self, scene: &Scene, t: f64, dr: f64) {
        self.apply_base_jump(scene, t, dr, 0.0);
    }

    /// The scene changed at the step boundary `t` (a command: a new drive, setpoint or twist;
    /// `old` is the scene before). The angle and the pose are continuous; a jump of the base's
    /// turning rate or velocity is an impulse in the base frame, applied here exactly as the
    /// drive's own kinks are. No allocation.
    pub fn scene_changed(
        &mut self,
        old_drive: DriveState,
        old_base: &BaseMotion,
        new: &Scene,
        t: f64,
    ) {
        self.base_cache.set(None);
        self.drive_end = (f64::NAN, DriveState::default());
        self.drive_start = (f64::NAN, DriveState::default());
        self.f_valid = false;
        if let Phase::Free {
            last_clear, ignore, ..
        } = self.phase
        {
            // Speeds changed: the safe interval of the contact search is stale.
            self.phase = Phase::Free {
                next_check: t,
                last_clear,
                ignore,
            };
        }
        if !self.started {
            // Not started yet: the start applies the velocity of the new scene from rest.
            return;
        }
        let b0 = self.base_from(old_base, old_drive, t);
        let b1 = self.base_state(new, t);
        self.base_cache.set(None);
        let (s, c) = b1.angle.sin_cos();
        let dv = [
            b1.velocity[0] - b0.velocity[0],
            b1.velocity[1] - b0.velocity[1],
        ];
        let dv_perp = (-s * dv[0] + c * dv[1]) / self.l;
        let dr = b1.rate - b0.rate;
        // In contact the track restarts at t even without a jump across the whisker: a change
        // along it (or of the drive's acceleration) changes the quasi-static rates too.
        if dr != 0.0 || dv_perp != 0.0 || matches!(self.phase, Phase::Contact(_)) {
            self.apply_base_jump(new, t, dr, dv_perp);
        }
    }

    /// Returns the whisker to rest (undeflected, no vibration, free) at the step boundary `t`;
    /// a whisker that is then inside an obstacle lands on it at the next step.
    pub fn reset(&mut self, t: f64) {
        self.base_cache.set(None);
        self.interp_cache.set(None);
        self.cubics = None;
        self.f_valid = false;
        self.phase = Phase::Free {
            next_check: t,
            last_clear: t,
            ignore: None,
        };
        self.released = None;
        self.recall.get_mut().clear();
        self.second = false;
        self.node = None;
        self.friction_switches = (f64::NAN, 0);
        self.set_free_basis();
        for i in 0..self.state.q.len() {
            self.state.q[i] = 0.0;
            self.state.qd[i] = 0.0;
        }
    }

    /// A jump of the base's turning rate `dr` [rad/s] and of its normal velocity `dv_perp`
    /// [reduced: L/s] at t: the frame's impulse on the modes, and in contact the jump of the
    /// quasi-static velocity (the track restarts at t).
    fn apply_base_jump(&mut self, scene: &Scene, t: f64, dr: f64, dv_perp: f64) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        for i in 0..self.basis.len() {
            self.state.qd[i] -= dr * self.proj.rotation[i] + dv_perp * self.proj.translation[i];
        }
        if let Phase::Contact(st) = self.phase {
            // Old quasi-static velocity just before t (interpolated on the old rates), new one
            // from a fresh solve after the jump.
            let ip_before = hermite(&st.a, &st.b, t);
            let (_, ud_before) = self.qs_profiles(&ip_before.v, &ip_before.d);
            let feature = st.feature;
            match self.solve_knot(
                scene,
                st.obstacle,
                feature,
                &st.a.spec,
                t,
                unknowns_of(&ip_before.v),
            ) {
                Ok(k) => {
                    let (_, ud_after) = self.knot_qs(&k);
                    let jump = QsJump {
                        du: QsProfile::default(),
                        dv: ud_before.combine(1.0, &ud_after, -1.0),
                    };
                    let mut ns = st;
                    ns.a = k;
                    ns.g_b = None;
                    ns.prev = None;
                    ns.last_miss = None;
                    ns.pending = None;
                    ns.det_sign = k.sol.jac_det.signum();
                    self.phase = Phase::Contact(ns);
                    self.add_velocity_jump(&jump);
                    self.schedule_next_knot(scene);
                }
                Err(e) => self.fail(scene, t, e),
            }
        }
    }

    fn add_velocity_jump(&mut self, jump: &QsJump) {
        let n = self.basis.len();
        let bref = self.basis_ref();
        let mut buf = [0.0; crate::model::modes::MAX_MODES];
        project_profile(bref, &jump.dv, &mut buf[..n]);
        for i in 0..n {
            self.state.qd[i] += buf[i];
        }
    }

    // ---- free phase ---------------------------------------------------------------------

    /// Contact detection over (t, t_end]: scheduled checks with a safe interval, bisection for
    /// the instant of first contact.
    fn detect_contact(&mut self, scene: &Scene, t: f64, t_end: f64) -> Option<(f64, usize, Touch)> {
        let Phase::Free {
            mut next_check,
            mut last_clear,
            mut ignore,
        } = self.phase
        else {
            return None;
        };
        let reach = self.setup.whisker.params().length_m;
        let max_rate = scene.drive.max_rate() + scene.base.angular.abs();
        let mut found = None;
        while next_check <= t_end {
            let tc = next_check.max(t);
            let b = self.base_state(scene, tc);
            // The rest shape is placed only for obstacles other than walls (whose distance
            // needs no placed points), once.
            let mut placed = false;
            let mut dmin = f64::INFINITY;
            let (mut hit, mut hit_gap) = (None, 0.0);
            for (i, o) in scene.obstacles.iter().enumerate() {
                if !o.visible_at(self.setup.plane_height_m) {
                    continue;
                }
                let coarse = o.coarse_distance(b.position, reach, tc);
                if coarse > 0.0 {
                    dmin = dmin.min(coarse);
                    continue;
                }
                let d = match self.rest.wall_distance(b.position, b.angle, o, tc) {
                    Some(d) => d,
                    None => {
                        if !placed {
                            self.rest.placed(b.position, b.angle, &mut self.world);
                            placed = true;
                        }
                        Probe {
                            obstacle: o,
                            world: &self.world,
                            rest: &self.rest,
                            t: tc,
                        }
                        .distance()
                    }
                };
                if ignore == Some(i) {
                    if d > 0.0 {
                        ignore = None;
                    } else {
                        // Still touching the surface it left: look again very soon.
                        dmin = dmin.min(0.0);
                        continue;
                    }
                }
                // `distance` is negative exactly when the whisker penetrates (for every shape).
                if d < 0.0 {
                    hit = Some(i);
                    hit_gap = d;
                    break;
                }
                dmin = dmin.min(d);
            }
            if let Some(i) = hit {
                // Penetrating already at the last clear time (right after a release): the whisker
                // lands on the obstacle; find where by rotating back to first touch.
                let d_clear = (last_clear < tc).then(|| self.gap_at(scene, i, last_clear, true));
                if let Some(d_clear) = d_clear.filter(|&d| d >= 0.0) {
                    let (t_hit, touch) =
                        self.locate_contact(scene, i, (last_clear, d_clear), (tc, hit_gap));
                    found = Some((t_hit, i, touch));
                } else {
                    found = Some((tc, i, Touch::Landing));
                }
                break;
            }
            last_clear = tc;
            // Largest speed of any whisker point, plus the fastest obstacle.
            let obstacle_speed = scene
                .obstacles
                .iter()
                .map(|o| o.velocity[0].hypot(o.velocity[1]))
                .fold(0.0, f64::max);
            let vmax = scene
                .base
                .max_speed(self.setup.base_offset_m[0].hypot(self.setup.base_offset_m[1]) + reach)
                + max_rate * reach
                + obstacle_speed;
            let safe = if vmax > 0.0 && dmin.is_finite() {
                dmin / vmax
            } else {
                f64::INFINITY
            };
            // Never step past the safe time, but recheck at most once per step: a penetration
            // found at the next check is located back in time by bisection, and no whisker
            // point moves more than a few tens of µm in a step.
            next_check = tc + safe.max(self.params.dt);
            if !next_check.is_finite() {
                next_check = f64::INFINITY;
                break;
            }
        }
        self.phase = Phase::Free {
            next_check,
            last_clear,
            ignore,
        };
        found
    }

    /// `f` of the probe of obstacle `i` against the rest shape placed at time `t`.
    fn probe_at<R>(&mut self, scene: &Scene, i: usize, t: f64, f: impl FnOnce(&Probe) -> R) -> R {
        let b = self.base_state(scene, t);
        self.rest.placed(b.position, b.angle, &mut self.world);
        f(&Probe {
            obstacle: &scene.obstacles[i],
            world: &self.world,
            rest: &self.rest,
            t,
        })
    }

    /// [`Probe::distance`] of obstacle `i` from the rest shape placed at time `t` (negative
    /// exactly when the whisker penetrates it); with `signed` false only its sign (±1).
    fn gap_at(&mut self, scene: &Scene, i: usize, t: f64, signed: bool) -> f64 {
        self.probe_at(scene, i, t, |probe| match signed {
            true => probe.distance(),
            false if probe.penetrates() => -1.0,
            false => 1.0,
        })
    }

    /// The first touch of obstacle `i` between `lo` (clear, gap ≥ 0) and `hi` (penetrating,
    /// gap < 0), each with its gap, to [`CONTACT_TIME_TOL_S`]: the time just past it and the
    /// feature touched. For a wall or a circle the gap is a signed distance, continuous in time:
    /// regula falsi (Anderson–Björck, as for the events); for a polygon, whose gap is only a
    /// sign inside, bisection.
    fn locate_contact(
        &mut self,
        scene: &Scene,
        i: usize,
        lo: (f64, f64),
        hi: (f64, f64),
    ) -> (f64, Touch) {
        let signed = !matches!(scene.obstacles[i].shape, Shape::Polygon { .. });
        let mut bracket = match signed {
            true => Bracket::new(lo, hi),
            false => Bracket::of_signs(lo.0, hi.0),
        };
        for _ in 0..80 {
            let Some(tm) = bracket.next(time_tol(CONTACT_TIME_TOL_S, bracket.hi)) else {
                break;
            };
            let g = self.gap_at(scene, i, tm, signed);
            bracket.update(tm, g);
        }
        let touch = self.probe_at(scene, i, bracket.lo, |p| p.touch());
        (bracket.hi, touch)
    }

    #[inline(never)]
    fn begin_contact(&mut self, scene: &Scene, t: f64, obstacle: usize, touch: Touch) {
        if touch == Touch::Landing {
            self.land(scene, t, obstacle);
            return;
        }
        let o = &scene.obstacles[obstacle];
        let (feature, arc) = match touch {
            Touch::Landing => unreachable!("handled above"),
            Touch::Vertex { vertex, arc } => (Feature::Vertex(vertex), arc),
            Touch::Face { face, arc } => (Feature::Face(face), arc),
            Touch::TipOnFace { face } => (Feature::TipFace(face), f64::NAN),
            Touch::Circle { arc } => (Feature::Circle, arc),
            Touch::TipOnCircle => (Feature::TipCircle, f64::NAN),
        };
        let b = self.base_state(scene, t);
        let clamp = self.clamp_at(&b);
        let sigma0 = if arc.is_nan() {
            self.sigma_tip
        } else {
            (arc / self.l).min(self.sigma_tip)
        };
        let spec = self.contact_template(o, feature, t, &clamp, sigma0);
        let warm = Unknowns {
            m0: 0.0,
            force: [0.0, 0.0],
            sigma: sigma0,
        };
        match self.solve_new_contact(scene, obstacle, feature, &spec, t, warm) {
            Ok(k) => {
                if k.spec.mu == 0.0 && spec.mu > 0.0 {
                    self.flags |= flag::FRICTION_JAM;
                }
                self.start_contact(scene, obstacle, feature, k)
            }
            Err(e) => self.fail(scene, t, e),
        }
    }

    /// The contact specification (side, orientation) of `feature` for the whisker at `clamp`,
    /// touching at σ₀.
    fn contact_template(
        &self,
        o: &Obstacle,
        feature: Feature,
        t: f64,
        clamp: &Clamp,
        sigma0: f64,
    ) -> ContactSpec {
        let surface = self.surface_at(o, feature, t);
        let shot = statics::shooting::Shot {
            base: clamp.base,
            angle: clamp.angle,
            curvature: clamp.curvature,
            m0: 0.0,
            force: [0.0, 0.0],
            sigma_end: sigma0,
        };
        let rest_end =
            statics::shooting::integrate_profile(&shot, statics::RUNTIME_STEPS, |_, _| {});
        let psi = rest_end[2];
        let nc = [-psi.sin(), psi.cos()];
        let inside = o.interior_point(t);
        let rel = [
            inside[0] / self.l - rest_end[0],
            inside[1] / self.l - rest_end[1],
        ];
        let side = if rel[0] * nc[0] + rel[1] * nc[1] >= 0.0 {
            1.0
        } else {
            -1.0
        };
        let at = match feature {
            Feature::TipFace(_) | Feature::TipCircle => WhiskerPoint::Tip,
            _ => WhiskerPoint::Interior,
        };
        ContactSpec {
            surface,
            at,
            mu: o.friction,
            friction: Friction::Slide { dir: 1.0 },
            side,
            orient: orient_along(&surface, &rest_end),
        }
    }

    /// Enters the contact phase with knot `k`: basis change and the quasi-static field's jump
    /// (the field before is that of a free whisker, zero).
    fn start_contact(&mut self, scene: &Scene, obstacle: usize, feature: Feature, k: Knot) {
        let st = ContactState {
            obstacle,
            feature,
            a: k,
            b: k,
            pending: None,
            det_sign: k.sol.jac_det.signum(),
            interval: 4,
            prev: None,
            last_miss: None,
            g_b: None,
        };
        self.phase = Phase::Contact(st);
        let eps = 1.0 - k.q[Q_SIGMA];
        self.change_basis(feature.condition(), eps, &QsJump::default());
        let (u, ud) = self.knot_qs(&k);
        self.add_jump_on_current(&QsJump {
            du: u.scaled(-1.0),
            dv: ud.scaled(-1.0),
        });
        self.events |= event::CONTACT;
        self.schedule_next_knot(scene);
    }

    /// Solves a contact that starts at t: frictionless first, because the direction in which
    /// the whisker slides over the surface follows from the kinematics, then with friction
    /// leaning against it (or sticking if it does not slide).
    fn solve_new_contact(
        &self,
        scene: &Scene,
        obstacle: usize,
        feature: Feature,
        template: &ContactSpec,
        t: f64,
        warm: Unknowns,
    ) -> Result<Knot, StaticsError> {
        let mut spec = *template;
        let mu = spec.mu;
        spec.mu = 0.0;
        spec.friction = Friction::Slide { dir: 1.0 };
        let k0 = self.solve_knot(scene, obstacle, feature, &spec, t, warm)?;
        if mu == 0.0 {
            return Ok(k0);
        }
        spec.mu = mu;
        spec.friction = slide_or_stick(&k0, mu);
        if matches!(spec.friction, Friction::Stick { .. }) {
            // A contact starts with (nearly) zero force, where sticking is singular (an
            // inextensible whisker cannot hold a point by bending alone) and the first-order slip
            // may vanish (a whisker turning about its base keeps its distance to a point it
            // touches): it starts sliding in the direction of the second-order motion, read a
            // couple of steps ahead (a fixed look-ahead, so that the choice does not depend on
            // the knot spacing); the friction events take over from there.
            let ahead = t + START_LOOKAHEAD_STEPS * self.params.dt;
            let mut probe = spec;
            probe.mu = 0.0;
            probe.friction = Friction::Slide { dir: 1.0 };
            let dir = match self.solve_knot(scene, obstacle, feature, &probe, ahead, k0.sol.x) {
                Ok(k1) if k1.sol.slip != k0.sol.slip => (k1.sol.slip - k0.sol.slip).signum(),
                _ => 1.0,
            };
            spec.friction = Friction::Slide { dir };
        }
        let kf = match self.solve_knot(scene, obstacle, feature, &spec, t, k0.sol.x) {
            Ok(k) => k,
            Err(e) => {
                // Friction changes the solution, and with it the direction of slip: the
                // frictionless direction need not be the frictional one. The other direction is
                // taken if it is consistent (the contact then slips that way); if neither is,
                // the contact sticks where it is (the frictionless solution holds it with no
                // tangential force; the friction events take over from there).
                let Friction::Slide { dir } = spec.friction else {
                    return Err(e);
                };
                let mut other = spec;
                other.friction = Friction::Slide { dir: -dir };
                match self.solve_knot(scene, obstacle, feature, &other, t, k0.sol.x) {
                    Ok(k) if k.rates.slip * -dir >= 0.0 => k,
                    _ => {
                        let mut stick = spec;
                        stick.friction = stick_anchor_for(&k0, &spec);
                        self.solve_knot(scene, obstacle, feature, &stick, t, k0.sol.x)
                            .map_err(|_| e)?
                    }
                }
            }
        };
        // At (nearly) zero force: within one step's change of it. At a first touch the force
        // is zero only up to where detection placed the touch, the integrator's error
        // (1e-7–1e-6 reduced), which an absolute threshold would make decide the jam.
        let at_zero = kf.sol.normal.abs() < kf.rates.normal.abs() * self.params.dt;
        if kf.rates.normal < 0.0 && k0.rates.normal > 0.0 && at_zero {
            // Frictional jam: the contact presses without friction, but with friction leaning
            // against its slip the force would have to pull. The quasi-static model has no
            // answer (the contact slips to first order, so it cannot stick either); it goes on
            // frictionless and the caller flags it.
            return Ok(k0);
        }
        Ok(kf)
    }

    /// Adds the projection of a quasi-static jump on the current basis to the modal state.
    fn add_jump_on_current(&mut self, jump: &QsJump) {
        let n = self.basis.len();
        let bref = self.basis_ref();
        let mut bu = [0.0; crate::model::modes::MAX_MODES];
        let mut bv = [0.0; crate::model::modes::MAX_MODES];
        project_jump(bref, jump, &mut bu[..n], &mut bv[..n]);
        for i in 0..n {
            self.state.q[i] += bu[i];
            self.state.qd[i] += bv[i];
        }
    }

    // ---- contact track ------------------------------------------------------------------

    fn schedule_next_knot(&mut self, scene: &Scene) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        // Read in place (copying the contact state out and back costs more than a recalled
        // solve); what changes is written back after the search.
        let Phase::Contact(st) = &self.phase else {
            return;
        };
        let dt = self.params.dt;
        // The next knot lies `interval` steps ahead on the step grid (deterministic placement).
        let ta = st.a.t;
        let grid = floor_nonneg(ta / dt + 1e-9);
        let tol = self.params.statics_tolerance;
        let max = self.params.statics_interval.max(1);
        let mut interval = st.interval.clamp(1, max);
        let (tb, solved, e, miss_record) = loop {
            let tb = (grid + interval.max(1) as f64) * dt;
            // An event a hair before a grid point (a stroke reversal falls on the grid) would put
            // the next knot at the instant the new friction law starts, where its event function
            // is zero to rounding and may read as crossed: judge it a step on instead.
            let tb = if tb - ta <= FRICTION_INSTANT_S {
                tb + dt
            } else {
                tb
            };
            let h = tb - ta;
            // Predictor: the cubic through the previous knot and a where the path is smooth
            // there, else the tangent at a. Not across more than twice the previous interval
            // (extrapolation amplifies the knots' own errors as (h/h_p)³).
            let prev = st.prev.filter(|p| ta - p.t >= 0.5 * h);
            let (predicted, predicted_rate) = match &prev {
                Some(p) => extrapolate_cubic(p, &PastKnot::of(&st.a), tb),
                None => (
                    std::array::from_fn(|i| st.a.q[i] + st.a.qd[i] * h),
                    std::array::from_fn(|i| st.a.qd[i]),
                ),
            };
            // Newton starts from the prediction plus the last knot's miss carried over (the
            // miss is systematic, q⁗ changing slowly), unless that moves it by more than
            // 1e-3 (the relative miss that already suggests another branch); the control below
            // still reads the cubic's own miss.
            let scale = prev.map(|p| {
                let big = h + (ta - p.t);
                big * big * h * h
            });
            let start = match (scale, &st.last_miss) {
                (Some(scale), Some(m)) => {
                    let c = m.corrected(&predicted, scale);
                    let m_scale = st.a.q[Q_M0].abs().max(M0_SCALE_FLOOR);
                    if track_distance(&c, &predicted, m_scale) < 1e-3 {
                        c
                    } else {
                        predicted
                    }
                }
                _ => predicted,
            };
            let r = self.continue_knot(
                scene,
                st.obstacle,
                st.feature,
                &st.a.spec,
                tb,
                unknowns_of(&start),
            );
            let kb = match &r {
                Ok(kb) => kb,
                // Past the end of the branch (a fold, the tip): close in on it with shorter
                // intervals, so that the last knots before it are dense where its rates grow.
                Err(_) if interval > 1 => {
                    interval = (interval / 4).max(1);
                    continue;
                }
                Err(_) => break (tb, r, 0.0, None),
            };
            // Error of the predictor: relative to the base moment (κ_qs), absolute in ε.
            let m_scale = kb.q[Q_M0].abs().max(M0_SCALE_FLOOR);
            let miss = track_distance(&kb.q, &predicted, m_scale);
            // A knot far off the predictor may sit on another branch of solutions (Newton
            // jumped): retry closer before accepting it.
            if miss > 8e-3 && interval > 1 {
                interval = (interval / 4).max(1);
                continue;
            }
            // q⁗ of the path (relative to the moment scale; ε absolute), estimated from the
            // predictor's miss.
            let q4 = match &prev {
                // The cubic predictor misses the value by q⁗·H²h²/24 and the rate by
                // q⁗·H·h·(H + h)/12 (H = h + h_p); the rate's miss grows first where the path
                // stops being polynomial (approaching a fold).
                Some(p) => {
                    let big = h + (ta - p.t);
                    let rate_miss = track_distance(&kb.qd, &predicted_rate, m_scale);
                    (miss * 24.0 / (big * big * h * h))
                        .max(rate_miss * 12.0 / (big * h * (big + h)))
                }
                // Without history: from the interpolant's own third derivative (an estimate of
                // order h⁻¹ in q⁗, conservative for small h).
                None => {
                    let third = |i: usize| {
                        (6.0 * (st.a.qd[i] + kb.qd[i]) / (h * h)
                            - 12.0 * (kb.q[i] - st.a.q[i]) / (h * h * h))
                            .abs()
                    };
                    2.0 * (third(Q_M0) / m_scale).max(third(Q_SIGMA)) / h
                }
            };
            // The Hermite interpolant's largest error on [a, b], q⁗h⁴/384. (Its second
            // derivative, which forces the modes, errs by O(q⁗h²) but with zero mean over each
            // interval: the modes, far slower than 1/h, respond to it at the order of h⁴ too.)
            let e = q4 * h.powi(4) / 384.0 / tol;
            // Rejected above the tolerance (the interval shrinks and b is solved again).
            if e > 1.0 && interval > 1 {
                interval = shrink(interval, e);
                continue;
            }
            let miss_record = scale.map(|scale| PredictorMiss::of(&kb.q, &predicted, scale));
            break (tb, r, e, miss_record);
        };
        let Phase::Contact(st) = &mut self.phase else {
            return;
        };
        st.last_miss = miss_record;
        st.interval = interval;
        match solved {
            Ok(kb) => {
                // Step-size control: the error estimate grows as h²…h⁴; aim at 0.5·tol, at
                // most doubling per knot.
                st.interval = if e < 0.5 / 16.0 {
                    (interval * 2).min(max)
                } else if e > 1.0 {
                    shrink(interval, e)
                } else {
                    let grow = (0.5 / e).sqrt().sqrt();
                    (((interval as f64) * grow) as u32).clamp(1, max)
                };
                st.b = kb;
                st.pending = None;
                self.check_events(scene);
            }
            Err(failed) => {
                // Close in from the last good knot on where the branch ends.
                st.b = st.a;
                self.locate_failure(scene, tb, &failed);
            }
        }
    }

    /// Called when the dynamics reach knot b: apply a pending event or move on.
    #[inline(never)]
    fn advance_track(&mut self, scene: &Scene) {
        self.f_valid = false;
        self.interp_cache.set(None);
        self.cubics = None;
        let Phase::Contact(st) = &mut self.phase else {
            return;
        };
        if let Some(e) = st.pending {
            let b = st.b;
            self.transition(scene, e, b);
            return;
        }
        if st.b.t > st.a.t {
            st.prev = Some(PastKnot::of(&st.a));
        }
        st.a = st.b;
        let t = st.a.t;
        self.maybe_drift(scene, t);
        self.schedule_next_knot(scene);
    }

    /// Moves the basis with the contact: when ε has drifted more than the drift tolerance from
    /// the basis' ε, to the table node nearest to it — through the drift ladder once the basis
    /// sits on a node (a contact starts, and events happen, at any ε).
    #[inline]
    fn maybe_drift(&mut self, scene: &Scene, t: f64) {
        let cond = self.basis.condition;
        if cond == TipCondition::Free {
            return;
        }
        let Some(c) = self.step_cubics() else {
            return;
        };
        let eps = 1.0 - c.sigma.value(t);
        if (eps - self.basis.eps).abs() <= self.params.drift_tolerance {
            return;
        }
        self.drift(scene, cond, eps);
    }

    /// After a step whose end made the forcing stale (a knot there starts a new stretch of
    /// the track; an event changes the basis): the forcing at its end `t` on what it ended
    /// with, the numbers the next step would compute at its start — so that the next step can
    /// be whole. Only where the track has a stretch ahead of t (or the whisker is free).
    #[inline]
    fn renew_forcing(&mut self, scene: &Scene, t: f64) {
        let ahead = match &self.phase {
            Phase::Free { .. } => true,
            Phase::Contact(st) => st.a.t <= t && st.b.t > t,
        };
        if !self.f_valid && ahead {
            self.forcing(scene, t, false);
            self.f_valid = true;
        }
    }

    /// [`Self::maybe_drift`] at the end of a step, at `t`. A drift invalidates the forcing
    /// at t (it is projected on the basis): it is computed again on the new basis, the numbers
    /// the next step would compute at its start, so that the next step can still be whole.
    #[inline]
    fn maybe_drift_after_step(&mut self, scene: &Scene, t: f64) {
        let valid = self.f_valid;
        self.maybe_drift(scene, t);
        if valid && !self.f_valid {
            self.forcing(scene, t, false);
            self.f_valid = true;
        }
    }

    /// The node of `ladder` a drift to `eps` goes to: the nearest one, but for hysteresis — a
    /// neighbouring node must be closer than the current one by half the tolerance, or a
    /// contact resting near a midpoint between nodes would switch back and forth (each switch
    /// a truncated projection).
    #[inline(always)]
    fn drift_target(&self, ladder: &DriftLadder, eps: f64) -> usize {
        let Some(k) = self.node else {
            return ladder.nearest(eps);
        };
        let target = ladder.nearest_from(k, eps);
        if target != k
            && (eps - ladder.eps(target)).abs() + 0.5 * self.params.drift_tolerance
                >= (eps - ladder.eps(k)).abs()
        {
            k
        } else {
            target
        }
    }

    /// Whether [`Self::drift`] to `eps` would change anything: move the basis, or flag ε
    /// outside the mode table. Within the hysteresis band past the tolerance it does not,
    /// and a run of whole steps goes on through it.
    #[inline(always)]
    fn drift_changes(&self, cond: TipCondition, eps: f64) -> bool {
        let (lo, hi) = self.bank.pinned.range();
        let ladder = self.bank.ladder(cond);
        match self.node {
            Some(k) if (lo..=hi).contains(&eps) && ladder.modes() == self.basis.len() => {
                self.drift_target(ladder, eps) != k
            }
            _ => true,
        }
    }

    /// [`Self::maybe_drift`] past the tolerance: to the node nearest `eps`.
    #[inline(never)]
    fn drift(&mut self, scene: &Scene, cond: TipCondition, eps: f64) {
        let (lo, hi) = self.bank.pinned.range();
        if !(lo..=hi).contains(&eps) {
            self.flags |= flag::OUTSIDE_TABLE;
        }
        // Borrowed from the bank's field (not through `self`): the state is written while it
        // is read.
        let ladder = self.bank.ladder(cond);
        let target = self.drift_target(ladder, eps);
        match self.node {
            _ if ladder.modes() != self.basis.len() => {
                self.change_basis(cond, eps, &QsJump::default());
            }
            Some(k) if k == target => {}
            Some(k) => {
                ladder.climb(k, target, &mut self.state, &mut self.scratch);
                copy_basis(ladder.basis(target), &mut self.basis);
                self.proj.copy_from(ladder.projections(target));
                let cache = &mut self.node_rows[usize::from(cond == TipCondition::Clamped)];
                let n = self.basis.len();
                match cache.get(target) {
                    Some(rows) => self.propagator.load(rows, n, self.params.dt),
                    None => {
                        let (k_s, zeta) =
                            (self.setup.whisker.k_s(), self.setup.whisker.damping_ratio());
                        self.propagator
                            .prepare(&self.basis, k_s, zeta, self.params.dt);
                        cache.keep(target, self.propagator.rows());
                    }
                }
                self.f_valid = false;
                self.node = Some(target);
                // A sliding contact drifts on in the same direction, a few steps later: the
                // next node's rows asked for from memory now (each whisker keeps its own, and
                // a large array's do not stay in the caches).
                let ahead = if target > k {
                    target + 1
                } else {
                    target.wrapping_sub(1)
                };
                if let Some(rows) = cache.get(ahead) {
                    prefetch(rows);
                }
            }
            None => {
                let eps_node = ladder.eps(target);
                self.change_basis(cond, eps_node, &QsJump::default());
                self.node = Some(target);
            }
        }
        let _ = scene;
    }

    // ---- output -------------------------------------------------------------------------

    fn sample(&mut self, scene: &Scene, t: f64, out: &mut WhiskerSample) {
        let b = self.base_state(scene, t);
        let (kd, kdd) = dynamic_curvature(&self.basis, &self.state, self.l);
        let mut s = WhiskerSample {
            base_angle_rad: b.angle,
            base_position_m: b.position,
            events: self.events,
            ..Default::default()
        };
        match &self.phase {
            Phase::Free { .. } => {
                s.kappa_qs_per_m = 0.0;
                s.kappa_per_m = kd;
                s.dkappa_per_m_s = kdd;
            }
            Phase::Contact(st) => {
                let ip: Interp = self.interp(st, t);
                let kq = -ip.v[Q_M0] / self.l;
                s.kappa_qs_per_m = kq;
                s.kappa_per_m = kq + kd;
                s.dkappa_per_m_s = -ip.d[Q_M0] / self.l + kdd;
                s.phase = if st.feature.condition() == TipCondition::Clamped {
                    PhaseKind::Sliding
                } else {
                    PhaseKind::Rolling
                };
                s.contact_s = 1.0 - ip.v[Q_SIGMA].clamp(0.0, self.sigma_tip);
                s.contact_point_m = [ip.v[Q_X] * self.l, ip.v[Q_Y] * self.l];
                let ei = self.setup.whisker.ei_base_n_m2();
                let fscale = ei / (self.l * self.l);
                s.force_n = [ip.v[Q_FX] * fscale, ip.v[Q_FY] * fscale];
                s.obstacle = st.obstacle;
                if self.second {
                    self.flags |= flag::SECOND_CONTACT;
                }
            }
        }
        s.moment_nm = self.setup.whisker.ei_base_n_m2() * s.kappa_per_m;
        s.flags = self.flags;
        self.flags &= !flag::TRANSIENT;
        *out = s;
    }
}

#[derive(Debug, Clone, Copy)]
enum Action {
    None,
    Kink(f64),
    Contact(usize, Touch),
    Knot,
}

fn copy_basis(src: &ModeBasis, dst: &mut ModeBasis) {
    dst.condition = src.condition;
    dst.eps = src.eps;
    copy_vec(&mut dst.kappa, &src.kappa);
    copy_vec(&mut dst.at_eps, &src.at_eps);
    copy_vec(&mut dst.at_base, &src.at_base);
}

/// `dst = src` within `dst`'s capacity; eight values (the default mode count) copied as a
/// fixed-size block rather than through a `memcpy` call (a drift copies nine such vectors).
#[inline]
pub(crate) fn copy_vec<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    if dst.len() == src.len() {
        match (
            <&mut [T; 8]>::try_from(&mut dst[..]),
            <&[T; 8]>::try_from(src),
        ) {
            (Ok(d), Ok(s)) => *d = *s,
            _ => dst.copy_from_slice(src),
        }
    } else {
        dst.clear();
        dst.extend_from_slice(src);
    }
}

/// A surface moved by `v` (reduced).
/// Which way along `surface` a whisker at `y = (x, y, ψ, …)` (reduced) points: +1 along a
/// line's direction or counter-clockwise about a circle, −1 the other way (1 for a point).
fn orient_along(surface: &Surface, y: &[f64; 4]) -> f64 {
    let tc = [y[2].cos(), y[2].sin()];
    let along = match *surface {
        Surface::Line { d, .. } => tc[0] * d[0] + tc[1] * d[1],
        Surface::Circle { c, .. } => tc[0] * -(y[1] - c[1]) + tc[1] * (y[0] - c[0]),
        Surface::Point { .. } => 1.0,
    };
    if along >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

fn translated(s: Surface, v: V2) -> Surface {
    match s {
        Surface::Point { p } => Surface::Point {
            p: [p[0] + v[0], p[1] + v[1]],
        },
        Surface::Line { p, d, n } => Surface::Line {
            p: [p[0] + v[0], p[1] + v[1]],
            d,
            n,
        },
        Surface::Circle { c, r } => Surface::Circle {
            c: [c[0] + v[0], c[1] + v[1]],
            r,
        },
    }
}

fn unknowns_of<const N: usize>(v: &[f64; N]) -> Unknowns {
    Unknowns {
        m0: v[Q_M0],
        force: [v[Q_FX], v[Q_FY]],
        sigma: v[Q_SIGMA],
    }
}

/// The knot interval after an error estimate `e` > 1 (relative to the tolerance, ∝ h⁴):
/// aimed at half the tolerance, at most a quarter of the old one, at least one step.
fn shrink(interval: u32, e: f64) -> u32 {
    let f = (0.5 / e).sqrt().sqrt().max(0.25);
    // (`as` truncates: the floor of a positive value.)
    (((interval as f64) * f) as u32).clamp(1, interval.saturating_sub(1).max(1))
}

/// Linear extrapolation of a knot's unknowns to time t (predictor of the continuation).
fn extrapolate(k: &Knot, t: f64) -> Unknowns {
    let dt = t - k.t;
    Unknowns {
        m0: k.q[Q_M0] + dt * k.qd[Q_M0],
        force: [k.q[Q_FX] + dt * k.qd[Q_FX], k.q[Q_FY] + dt * k.qd[Q_FY]],
        sigma: k.q[Q_SIGMA] + dt * k.qd[Q_SIGMA],
    }
}

/// Friction law at first touch: slide in the direction of the frictionless slip rate, or
/// stick if the contact does not slip.
fn slide_or_stick(k: &Knot, mu: f64) -> Friction {
    if mu == 0.0 {
        return Friction::Slide { dir: 1.0 };
    }
    let r = k.rates.slip;
    if r.abs() < 1e-6 {
        stick_anchor(k)
    } else {
        Friction::Slide { dir: r.signum() }
    }
}

/// Sticking on the surface of `spec` at the contact point and material point of knot `k` (a
/// contact on another element of the obstacle): the slip coordinate of `statics` there.
fn stick_here(spec: &ContactSpec, k: &Knot) -> Friction {
    let (y, sigma) = ([k.sol.end.y[0], k.sol.end.y[1]], k.sol.x.sigma);
    let anchor = match spec.surface {
        Surface::Point { .. } => -sigma,
        Surface::Line { p, d, .. } => {
            let lambda = (y[0] - p[0]) * d[0] + (y[1] - p[1]) * d[1];
            if spec.at == WhiskerPoint::Interior {
                lambda - spec.orient * sigma
            } else {
                lambda
            }
        }
        Surface::Circle { c, .. } => (y[1] - c[1]).atan2(y[0] - c[0]),
    };
    Friction::Stick { anchor, sigma }
}

fn stick_anchor(k: &Knot) -> Friction {
    stick_anchor_for(k, &k.spec)
}

fn stick_anchor_for(k: &Knot, spec: &ContactSpec) -> Friction {
    match spec.surface {
        Surface::Circle { .. } => Friction::Stick {
            anchor: k.sol.beta,
            sigma: k.sol.x.sigma,
        },
        _ => Friction::Stick {
            anchor: k.sol.slip,
            sigma: k.sol.x.sigma,
        },
    }
}
