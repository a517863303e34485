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
mod free;
mod knots;
mod landing;
#[cfg(test)]
mod onset_tests;
mod recall;
mod stepping;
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
