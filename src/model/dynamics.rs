//! Modal dynamics about the quasi-static profile (Results, "Whisker resonant dynamics";
//! Methods, eqs 36–50).
//!
//! The whisker's displacement is `U = U_qs + u` with `u = Σ q_i V_i` on the current mode basis
//! (reduced units: lengths in L, s from apex to base; U positive in the direction of
//! protraction, so the angle is θ = −U' and the base curvature κ = θ'(1)/L = −U''(1)/L).
//! Each mode obeys `q̈_i + 2ζω_i q̇_i + ω_i² q_i = f_i`, `f_i = −∫ s²Ü_qs V_i ds` (eq 42),
//! advanced by [`propagator`] exactly for forcing linear over a step. At an event the basis
//! changes and [`projection`] carries `(u, u̇)` across with continuity of U and U̇.
//! Outputs: `κ = κ_qs + κ_dyn` with `κ_dyn = −Σ q_i V_i''(1)/L` and
//! `dκ_dyn/dt = −Σ q̇_i V_i''(1)/L` (from the modal velocities, never by differencing κ).

pub mod events;
pub mod profile;
pub mod projection;
pub mod propagator;

use crate::model::modes::{ModeBasis, MAX_MODES};
pub use propagator::StepCoeffs;

/// Modal amplitudes and velocities on a basis (reduced length units; velocities per second).
#[derive(Debug, Clone, PartialEq)]
pub struct ModalState {
    /// q_i.
    pub q: Vec<f64>,
    /// q̇_i.
    pub qd: Vec<f64>,
}

impl ModalState {
    /// `n` modes at rest, with room for [`MAX_MODES`] so that later resizes do not allocate.
    pub fn zeros(n: usize) -> Self {
        let mut s = Self {
            q: Vec::with_capacity(MAX_MODES),
            qd: Vec::with_capacity(MAX_MODES),
        };
        s.resize(n);
        s
    }

    /// Sets the number of modes to `n` (≤ capacity: no allocation), all at rest.
    pub fn resize(&mut self, n: usize) {
        self.q.clear();
        self.qd.clear();
        self.q.resize(n, 0.0);
        self.qd.resize(n, 0.0);
    }

    /// Number of modes.
    pub fn len(&self) -> usize {
        self.q.len()
    }

    /// True when there is no mode.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// Mechanical energy of the dynamic part in reduced units, `½Σ(q̇_i² + ω_i²q_i²)`.
    pub fn energy(&self, omega: &[f64]) -> f64 {
        self.q
            .iter()
            .zip(&self.qd)
            .zip(omega)
            .map(|((q, v), w)| 0.5 * (v * v + w * w * q * q))
            .sum()
    }
}

/// One step's coefficients for every mode of a basis, stored by coefficient (all modes' `a`,
/// then all `c`, …: the layout in which a step is a few wide multiply-adds across modes).
#[derive(Debug, Clone, PartialEq)]
pub struct Propagator {
    /// Rows a, c, b, d, g0, h0, g1, h1 of [`StepCoeffs`], `n` values each.
    rows: Vec<f64>,
    n: usize,
    dt: f64,
    /// Steps since tiny amplitudes were last flushed to zero.
    since_flush: u32,
    /// The CPU runs AVX (detected once, when the propagator is made).
    avx: bool,
}

/// Whether this CPU runs the AVX builds of the step kernels.
pub(crate) fn cpu_has_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Coefficient rows of a [`Propagator`] per mode: a, c, b, d, g0, h0, g1, h1.
pub const ROWS: usize = 8;

impl Propagator {
    /// An empty propagator with room for [`MAX_MODES`] modes.
    pub fn new() -> Self {
        Self {
            rows: Vec::with_capacity(ROWS * MAX_MODES),
            n: 0,
            dt: 0.0,
            since_flush: 0,
            avx: cpu_has_avx(),
        }
    }

    /// Whether the AVX builds of the kernels run here.
    pub fn avx(&self) -> bool {
        self.avx
    }

    /// Coefficients for `basis` with time scale `k_s` (ω_i = κ_i/k), damping `zeta` and step
    /// `dt` [s]. No allocation.
    pub fn prepare(&mut self, basis: &ModeBasis, k_s: f64, zeta: f64, dt: f64) {
        let n = basis.kappa.len();
        self.n = n;
        self.rows.clear();
        self.rows.resize(ROWS * n, 0.0);
        for (i, &k) in basis.kappa.iter().enumerate() {
            let c = StepCoeffs::new(k / k_s, zeta, dt);
            for (r, v) in [c.a, c.c, c.b, c.d, c.g0, c.h0, c.g1, c.h1]
                .into_iter()
                .enumerate()
            {
                self.rows[r * n + i] = v;
            }
        }
        self.dt = dt;
    }

    /// The step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The coefficient rows (8 rows of [`Self::modes`] values), to keep and [`Self::load`]
    /// later.
    pub fn rows(&self) -> &[f64] {
        &self.rows
    }

    /// Modes of the prepared basis.
    pub fn modes(&self) -> usize {
        self.n
    }

    /// Restores coefficients kept from [`Self::rows`] of a propagator prepared for `n` modes
    /// with step `dt` [s]: the same propagator as preparing it again. No allocation.
    pub fn load(&mut self, rows: &[f64], n: usize, dt: f64) {
        debug_assert_eq!(rows.len(), ROWS * n);
        self.n = n;
        self.rows.clear();
        self.rows.extend_from_slice(rows);
        self.dt = dt;
    }

    /// Advances `state` one step with modal forcing `f0` at the step's start and `f1` at its
    /// end (eq 42, reduced units per s²): for each mode exactly [`StepCoeffs::apply`].
    #[inline]
    pub fn step(&mut self, state: &mut ModalState, f0: &[f64], f1: &[f64]) {
        let n = self.n;
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        let (f0, f1) = (&f0[..n], &f1[..n]);
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx {
                // SAFETY: the CPU supports AVX (detected when the propagator was made).
                unsafe { step_rows_avx(&self.rows, q, qd, f0, f1) };
                self.count_step(state);
                return;
            }
        }
        step_rows(&self.rows, q, qd, f0, f1);
        self.count_step(state);
    }

    /// [`Self::step`] with the forcing at the step's end computed here as `f1_i = −θ̈·r_i`
    /// (a turning frame alone: `rotation` = r, the base rotation's projections; θ̈ [rad/s²])
    /// and written to `f1` for the next step: the same numbers as computing `f1` first, without
    /// storing it and reading it back.
    #[inline(always)]
    pub fn step_turning(
        &mut self,
        state: &mut ModalState,
        f0: &[f64],
        f1: &mut [f64],
        rotation: &[f64],
        theta_dd: f64,
    ) {
        let n = self.n;
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        let (f0, f1, ro) = (&f0[..n], &mut f1[..n], &rotation[..n]);
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx {
                // SAFETY: the CPU supports AVX (detected when the propagator was made).
                unsafe { step_turning_avx(&self.rows, q, qd, f0, f1, ro, theta_dd) };
                self.count_step(state);
                return;
            }
        }
        step_turning_rows(&self.rows, q, qd, f0, f1, ro, theta_dd);
        self.count_step(state);
    }

    /// [`Self::step_turning`] over consecutive whole steps, one turning acceleration θ̈ per
    /// step (`theta_dd`, the drive's at each step's end): before each step `f1` moves to `f0`,
    /// as the caller of a single step does, and `f0`/`f1` end as after the last step. The same
    /// operations in the same order as that many single steps (the same bits), without leaving
    /// the kernel between them. No allocation.
    pub fn step_turning_run(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        rotation: &[f64],
        theta_dd: &[f64],
    ) {
        if let Some(Ok(ro)) = rotation.get(..8).map(<&[f64; 8]>::try_from) {
            let avx = self.avx;
            if self.run8(state, f0, f1, theta_dd, |rows, q, qd, f0, f1, part| {
                #[cfg(target_arch = "x86_64")]
                if avx {
                    // SAFETY: the CPU supports AVX (detected when the propagator was made).
                    unsafe { turning_run_avx(rows, q, qd, f0, f1, ro, part) };
                    return;
                }
                turning_run(rows, q, qd, f0, f1, ro, part)
            }) {
                return;
            }
        }
        self.step_turning_run_any(state, f0, f1, rotation, theta_dd);
    }

    /// [`Self::step_turning_run`] for any number of modes.
    #[cold]
    #[inline(never)]
    fn step_turning_run_any(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        rotation: &[f64],
        theta_dd: &[f64],
    ) {
        let n = self.n;
        self.run_any(state, f0, f1, theta_dd, |rows, q, qd, f0, f1, a| {
            step_turning_rows(rows, q, qd, f0, f1, &rotation[..n], a)
        });
    }

    /// [`Self::step_contact`] over consecutive whole steps, one `accel` (θ̈ and the contact's
    /// displacement and slope accelerations) per step: as [`Self::step_turning_run`], the same
    /// operations in the same order as that many single steps. No allocation.
    pub fn step_contact_run(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        shapes: [&[f64]; 3],
        accel: &[[f64; 3]],
    ) {
        let shape = |k: usize| shapes[k].get(..8).map(<&[f64; 8]>::try_from);
        if let (Some(Ok(ro)), Some(Ok(di)), Some(Ok(sl))) = (shape(0), shape(1), shape(2)) {
            let avx = self.avx;
            if self.run8(state, f0, f1, accel, |rows, q, qd, f0, f1, part| {
                #[cfg(target_arch = "x86_64")]
                if avx {
                    // SAFETY: the CPU supports AVX (detected when the propagator was made).
                    unsafe { contact_run_avx(rows, q, qd, f0, f1, [ro, di, sl], part) };
                    return;
                }
                contact_run(rows, q, qd, f0, f1, [ro, di, sl], part)
            }) {
                return;
            }
        }
        self.step_contact_run_any(state, f0, f1, shapes, accel);
    }

    /// [`Self::step_contact_run`] for any number of modes.
    #[cold]
    #[inline(never)]
    fn step_contact_run_any(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        shapes: [&[f64]; 3],
        accel: &[[f64; 3]],
    ) {
        let n = self.n;
        self.run_any(state, f0, f1, accel, |rows, q, qd, f0, f1, a| {
            let shapes = [&shapes[0][..n], &shapes[1][..n], &shapes[2][..n]];
            step_contact_rows(rows, q, qd, f0, f1, shapes, a)
        });
    }

    /// A run of `steps` on eight modes in fixed-size arrays (the common count, checked once per
    /// run): `kernel(rows, q, q̇, f0, f1, part)` on the parts that end where the flush of tiny
    /// amplitudes falls ([`flush_parts`]). Returns false, having done nothing, unless the
    /// propagator and the whole state have eight modes.
    #[inline(always)]
    fn run8<T>(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        steps: &[T],
        mut kernel: impl FnMut(
            &[f64; 64],
            &mut [f64; 8],
            &mut [f64; 8],
            &mut [f64; 8],
            &mut [f64; 8],
            &[T],
        ),
    ) -> bool {
        let (8, Ok(rows), Ok(q), Ok(qd), Some(Ok(f0)), Some(Ok(f1))) = (
            self.n,
            <&[f64; 64]>::try_from(&self.rows[..]),
            <&mut [f64; 8]>::try_from(&mut state.q[..]),
            <&mut [f64; 8]>::try_from(&mut state.qd[..]),
            f0.get_mut(..8).map(<&mut [f64; 8]>::try_from),
            f1.get_mut(..8).map(<&mut [f64; 8]>::try_from),
        ) else {
            return false;
        };
        flush_parts(&mut self.since_flush, steps, |part, flush| {
            kernel(rows, q, qd, f0, f1, part);
            if flush {
                // q and q̇ are the whole state.
                flush_values(q);
                flush_values(qd);
            }
        });
        true
    }

    /// [`Self::run8`] for any number of modes: `step(rows, q, q̇, f0, f1, entry)` per step,
    /// `f1` moved to `f0` before each (what the single steps do).
    #[inline(always)]
    fn run_any<T: Copy>(
        &mut self,
        state: &mut ModalState,
        f0: &mut [f64],
        f1: &mut [f64],
        steps: &[T],
        mut step: impl FnMut(&[f64], &mut [f64], &mut [f64], &[f64], &mut [f64], T),
    ) {
        let (n, rows) = (self.n, &self.rows);
        flush_parts(&mut self.since_flush, steps, |part, flush| {
            for &a in part {
                f0[..n].copy_from_slice(&f1[..n]);
                step(
                    rows,
                    &mut state.q[..n],
                    &mut state.qd[..n],
                    &f0[..n],
                    &mut f1[..n],
                    a,
                );
            }
            if flush {
                flush_all(state);
            }
        });
    }

    /// [`Self::step`] with the forcing at the step's end of a base at rest in contact computed
    /// here: `f1_i = −(θ̈·r_i + d̈·φd_i + ä·φa_i)` (`shapes` = the projections of the base
    /// rotation and of the contact's unit displacement and slope; `accel` = θ̈ [rad/s²] and the
    /// contact's displacement and slope accelerations, reduced), written to `f1` for the next
    /// step. The same numbers as computing `f1` first.
    #[inline(always)]
    pub fn step_contact(
        &mut self,
        state: &mut ModalState,
        f0: &[f64],
        f1: &mut [f64],
        shapes: [&[f64]; 3],
        accel: [f64; 3],
    ) {
        let n = self.n;
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        let (f0, f1) = (&f0[..n], &mut f1[..n]);
        let shapes = [&shapes[0][..n], &shapes[1][..n], &shapes[2][..n]];
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx {
                // SAFETY: the CPU supports AVX (detected when the propagator was made).
                unsafe { step_contact_avx(&self.rows, q, qd, f0, f1, shapes, accel) };
                self.count_step(state);
                return;
            }
        }
        step_contact_rows(&self.rows, q, qd, f0, f1, shapes, accel);
        self.count_step(state);
    }

    /// Flushes tiny amplitudes every [`propagator::FLUSH_EVERY`] steps.
    #[inline]
    fn count_step(&mut self, state: &mut ModalState) {
        self.since_flush += 1;
        if self.since_flush >= propagator::FLUSH_EVERY {
            self.since_flush = 0;
            flush_all(state);
        }
    }

    /// Advances `state` one step without forcing.
    #[inline]
    pub fn step_free(&mut self, state: &mut ModalState) {
        let n = self.n;
        let (q, qd) = (&mut state.q[..n], &mut state.qd[..n]);
        let row = |r: usize| &self.rows[r * n..(r + 1) * n];
        let (a, c, b, d) = (row(0), row(1), row(2), row(3));
        for i in 0..n {
            let (x, v) = (q[i], qd[i]);
            q[i] = a[i] * x + b[i] * v;
            qd[i] = c[i] * x + d[i] * v;
        }
        self.count_step(state);
    }
}

/// One forced step of every mode from the coefficient rows (all slices `n` long, `rows`
/// 8n): the operations of [`StepCoeffs::apply`], in its order.
#[inline(always)]
fn step_rows(rows: &[f64], q: &mut [f64], qd: &mut [f64], f0: &[f64], f1: &[f64]) {
    // The default mode count with its sizes known at compile time (no bounds checks, the loop
    // unrolled); any other count through the general loop. The same operations either way.
    if let (Ok(rows), Ok(q), Ok(qd), Ok(f0), Ok(f1)) = (
        <&[f64; 64]>::try_from(rows),
        <&mut [f64; 8]>::try_from(&mut *q),
        <&mut [f64; 8]>::try_from(&mut *qd),
        <&[f64; 8]>::try_from(f0),
        <&[f64; 8]>::try_from(f1),
    ) {
        return step_rows_fixed(rows, q, qd, f0, f1);
    }
    let n = q.len();
    let row = |r: usize| &rows[r * n..(r + 1) * n];
    let (a, c, b, d) = (row(0), row(1), row(2), row(3));
    let (g0, h0, g1, h1) = (row(4), row(5), row(6), row(7));
    let (qd, f0, f1) = (&mut qd[..n], &f0[..n], &f1[..n]);
    for i in 0..n {
        let (x, v) = (q[i], qd[i]);
        q[i] = a[i] * x + b[i] * v + g0[i] * f0[i] + g1[i] * f1[i];
        qd[i] = c[i] * x + d[i] * v + h0[i] * f0[i] + h1[i] * f1[i];
    }
}

/// The forcing of a turning frame into `f1`, then [`step_rows`].
#[inline(always)]
fn step_turning_rows(
    rows: &[f64],
    q: &mut [f64],
    qd: &mut [f64],
    f0: &[f64],
    f1: &mut [f64],
    ro: &[f64],
    theta_dd: f64,
) {
    if let (Ok(rows), Ok(q), Ok(qd), Ok(f0), Ok(f1), Ok(ro)) = (
        <&[f64; 64]>::try_from(rows),
        <&mut [f64; 8]>::try_from(&mut *q),
        <&mut [f64; 8]>::try_from(&mut *qd),
        <&[f64; 8]>::try_from(f0),
        <&mut [f64; 8]>::try_from(&mut *f1),
        <&[f64; 8]>::try_from(ro),
    ) {
        // The default mode count, sizes known at compile time (as in `step_rows`).
        for i in 0..8 {
            f1[i] = -(theta_dd * ro[i]);
        }
        return step_rows_fixed(rows, q, qd, f0, f1);
    }
    for (o, r) in f1.iter_mut().zip(ro) {
        *o = -(theta_dd * r);
    }
    step_rows(rows, q, qd, f0, f1);
}

/// [`step_turning_rows`] compiled for AVX (as [`step_rows_avx`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn step_turning_avx(
    rows: &[f64],
    q: &mut [f64],
    qd: &mut [f64],
    f0: &[f64],
    f1: &mut [f64],
    ro: &[f64],
    theta_dd: f64,
) {
    step_turning_rows(rows, q, qd, f0, f1, ro, theta_dd)
}

/// Calls `take(part, flush)` on consecutive parts of `steps` (one entry per step) that end
/// where the flush of tiny amplitudes falls, counting them on `since_flush` as that many
/// [`Propagator::count_step`]s would; `flush`: the part reached the flush, and the caller
/// flushes the whole state after it.
#[inline(always)]
fn flush_parts<T>(since_flush: &mut u32, steps: &[T], mut take: impl FnMut(&[T], bool)) {
    let mut done = 0;
    while done < steps.len() {
        let until_flush =
            (propagator::FLUSH_EVERY - (*since_flush).min(propagator::FLUSH_EVERY - 1)) as usize;
        let part = &steps[done..(done + until_flush).min(steps.len())];
        *since_flush += part.len() as u32;
        debug_assert!(*since_flush <= propagator::FLUSH_EVERY);
        let flush = *since_flush >= propagator::FLUSH_EVERY;
        if flush {
            *since_flush = 0;
        }
        take(part, flush);
        done += part.len();
    }
}

/// The flush of tiny amplitudes over the whole state.
#[inline]
fn flush_all(state: &mut ModalState) {
    flush_values(&mut state.q);
    flush_values(&mut state.qd);
}

/// The flush of tiny amplitudes over `values`.
#[inline]
fn flush_values(values: &mut [f64]) {
    for v in values {
        *v = propagator::flush_tiny(*v);
    }
}

/// Whole steps of eight modes in a turning frame, one θ̈ per step, `f1` moving to `f0` before
/// each (see [`Propagator::step_turning_run`]).
#[inline(always)]
fn turning_run(
    rows: &[f64; 64],
    q: &mut [f64; 8],
    qd: &mut [f64; 8],
    f0: &mut [f64; 8],
    f1: &mut [f64; 8],
    ro: &[f64; 8],
    theta_dd: &[f64],
) {
    for &a in theta_dd {
        *f0 = *f1;
        for i in 0..8 {
            f1[i] = -(a * ro[i]);
        }
        step_rows_fixed(rows, q, qd, f0, f1);
    }
}

/// [`turning_run`] compiled for AVX (as [`step_rows_avx`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn turning_run_avx(
    rows: &[f64; 64],
    q: &mut [f64; 8],
    qd: &mut [f64; 8],
    f0: &mut [f64; 8],
    f1: &mut [f64; 8],
    ro: &[f64; 8],
    theta_dd: &[f64],
) {
    turning_run(rows, q, qd, f0, f1, ro, theta_dd)
}

/// Whole steps of eight modes of a base at rest in contact, one acceleration triple per step,
/// `f1` moving to `f0` before each (see [`Propagator::step_contact_run`]).
#[inline(always)]
fn contact_run(
    rows: &[f64; 64],
    q: &mut [f64; 8],
    qd: &mut [f64; 8],
    f0: &mut [f64; 8],
    f1: &mut [f64; 8],
    [ro, di, sl]: [&[f64; 8]; 3],
    accel: &[[f64; 3]],
) {
    for &[theta_dd, ddd, add] in accel {
        *f0 = *f1;
        for i in 0..8 {
            f1[i] = -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
        }
        step_rows_fixed(rows, q, qd, f0, f1);
    }
}

/// [`contact_run`] compiled for AVX (as [`step_rows_avx`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn contact_run_avx(
    rows: &[f64; 64],
    q: &mut [f64; 8],
    qd: &mut [f64; 8],
    f0: &mut [f64; 8],
    f1: &mut [f64; 8],
    shapes: [&[f64; 8]; 3],
    accel: &[[f64; 3]],
) {
    contact_run(rows, q, qd, f0, f1, shapes, accel)
}

/// The forcing of a base at rest in contact into `f1`, then [`step_rows`].
#[inline(always)]
fn step_contact_rows(
    rows: &[f64],
    q: &mut [f64],
    qd: &mut [f64],
    f0: &[f64],
    f1: &mut [f64],
    shapes: [&[f64]; 3],
    accel: [f64; 3],
) {
    let [ro, di, sl] = shapes;
    let [theta_dd, ddd, add] = accel;
    if let (Ok(rows), Ok(q), Ok(qd), Ok(f0), Ok(f1), Ok(ro), Ok(di), Ok(sl)) = (
        <&[f64; 64]>::try_from(rows),
        <&mut [f64; 8]>::try_from(&mut *q),
        <&mut [f64; 8]>::try_from(&mut *qd),
        <&[f64; 8]>::try_from(f0),
        <&mut [f64; 8]>::try_from(&mut *f1),
        <&[f64; 8]>::try_from(ro),
        <&[f64; 8]>::try_from(di),
        <&[f64; 8]>::try_from(sl),
    ) {
        for i in 0..8 {
            f1[i] = -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
        }
        return step_rows_fixed(rows, q, qd, f0, f1);
    }
    for (i, o) in f1.iter_mut().enumerate() {
        *o = -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]);
    }
    step_rows(rows, q, qd, f0, f1);
}

/// [`step_contact_rows`] compiled for AVX (as [`step_rows_avx`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn step_contact_avx(
    rows: &[f64],
    q: &mut [f64],
    qd: &mut [f64],
    f0: &[f64],
    f1: &mut [f64],
    shapes: [&[f64]; 3],
    accel: [f64; 3],
) {
    step_contact_rows(rows, q, qd, f0, f1, shapes, accel)
}

/// [`step_rows`] for exactly `N` modes (`R` = 8N).
#[inline(always)]
fn step_rows_fixed<const N: usize, const R: usize>(
    rows: &[f64; R],
    q: &mut [f64; N],
    qd: &mut [f64; N],
    f0: &[f64; N],
    f1: &[f64; N],
) {
    let row = |r: usize| -> &[f64; N] { rows[r * N..(r + 1) * N].try_into().expect("8N rows") };
    let (a, c, b, d) = (row(0), row(1), row(2), row(3));
    let (g0, h0, g1, h1) = (row(4), row(5), row(6), row(7));
    for i in 0..N {
        let (x, v) = (q[i], qd[i]);
        q[i] = a[i] * x + b[i] * v + g0[i] * f0[i] + g1[i] * f1[i];
        qd[i] = c[i] * x + d[i] * v + h0[i] * f0[i] + h1[i] * f1[i];
    }
}

/// [`step_rows`] compiled for AVX (four modes per operation; separate multiplies and adds, no
/// fused ones, so the same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn step_rows_avx(rows: &[f64], q: &mut [f64], qd: &mut [f64], f0: &[f64], f1: &[f64]) {
    step_rows(rows, q, qd, f0, f1)
}

impl Default for Propagator {
    fn default() -> Self {
        Self::new()
    }
}

/// `(κ_dyn [1/m], dκ_dyn/dt [1/(m·s)])` of a modal state: `−Σ q_i V_i''(1)/L` and
/// `−Σ q̇_i V_i''(1)/L`, with `cone_length_m` = L.
#[inline]
pub fn dynamic_curvature(basis: &ModeBasis, state: &ModalState, cone_length_m: f64) -> (f64, f64) {
    let (mut k, mut kd) = (0.0, 0.0);
    for ((b, q), qd) in basis.at_base.iter().zip(&state.q).zip(&state.qd) {
        k += q * b.m;
        kd += qd * b.m;
    }
    (-k / cone_length_m, -kd / cone_length_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::modes::TipCondition;

    /// Coefficients kept and loaded back make the same propagator as preparing it again.
    #[test]
    fn loaded_rows_are_the_prepared_propagator() {
        let mut basis = ModeBasis::with_capacity(TipCondition::Pinned, 8);
        basis.kappa = (0..8).map(|i| 7.0 + 11.0 * (i * i) as f64).collect();
        let mut p = Propagator::new();
        p.prepare(&basis, 3e-3, 0.12, 5e-5);
        let mut q = Propagator::new();
        q.load(p.rows(), p.modes(), p.dt());
        assert_eq!(p, q);
    }

    /// Steps taken in one run of the turning kernel are the single steps, bit for bit: the
    /// state, both forcing vectors and the flushes of tiny amplitudes between them (a run of
    /// 600 crosses two), for eight modes (the fixed-size kernels, AVX or not) and for six.
    #[test]
    fn a_turning_run_is_its_single_steps() {
        for (n, avx) in [(8usize, true), (8, false), (6, true)] {
            let mut basis = ModeBasis::with_capacity(TipCondition::Free, n);
            basis.kappa = (0..n).map(|i| 3.5 + 9.0 * (i * i) as f64).collect();
            let mut one = Propagator::new();
            one.prepare(&basis, 2e-3, 0.1, 5e-5);
            one.avx &= avx;
            let mut run = one.clone();
            // The last mode unforced and tiny: a flush sets it to zero.
            let ro: Vec<f64> = (0..n)
                .map(|i| {
                    if i + 1 < n {
                        0.3 / (i as f64 + 1.0)
                    } else {
                        0.0
                    }
                })
                .collect();
            let accel: Vec<f64> = (0..600).map(|k| 80.0 * (k as f64 * 0.01).cos()).collect();
            let mut a = ModalState::zeros(n);
            for i in 0..n {
                a.q[i] = 1e-3 * (i as f64 + 0.5);
                a.qd[i] = -1e-3 * i as f64;
            }
            (a.q[n - 1], a.qd[n - 1]) = (1e-200, 0.0);
            let mut b = a.clone();
            let (mut f0a, mut f1a) = (vec![0.5; n], vec![-0.25; n]);
            (f0a[n - 1], f1a[n - 1]) = (0.0, 0.0);
            let (mut f0b, mut f1b) = (f0a.clone(), f1a.clone());
            // Start mid-way between two flushes.
            for _ in 0..100 {
                one.count_step(&mut a);
                run.count_step(&mut b);
            }
            for &t in &accel {
                std::mem::swap(&mut f0a, &mut f1a);
                one.step_turning(&mut a, &f0a, &mut f1a, &ro, t);
            }
            run.step_turning_run(&mut b, &mut f0b, &mut f1b, &ro, &accel);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.q), bits(&b.q), "n = {n}");
            assert_eq!(bits(&a.qd), bits(&b.qd), "n = {n}");
            assert_eq!(
                (bits(&f0a), bits(&f1a)),
                (bits(&f0b), bits(&f1b)),
                "n = {n}"
            );
            assert_eq!(one.since_flush, run.since_flush);
            assert_eq!(a.q[n - 1], 0.0, "flushed");
            assert!(a.q[..n - 1].iter().all(|&x| x != 0.0));
        }
    }

    /// The same for the contact kernel's runs.
    #[test]
    fn a_contact_run_is_its_single_steps() {
        for (n, avx) in [(8usize, true), (8, false), (6, true)] {
            let mut basis = ModeBasis::with_capacity(TipCondition::Clamped, n);
            basis.kappa = (0..n).map(|i| 5.5 + 12.0 * (i * i) as f64).collect();
            let mut one = Propagator::new();
            one.prepare(&basis, 2e-3, 0.1, 5e-5);
            one.avx &= avx;
            let mut run = one.clone();
            let shape = |k: f64| (0..n).map(|i| k / (i as f64 + 1.5)).collect::<Vec<f64>>();
            let (ro, di, sl) = (shape(0.3), shape(-1.1), shape(0.7));
            let accel: Vec<[f64; 3]> = (0..600)
                .map(|k| {
                    let x = k as f64 * 0.01;
                    [80.0 * x.cos(), 3e3 * x.sin(), -2e3 * (1.0 + x)]
                })
                .collect();
            let mut a = ModalState::zeros(n);
            for i in 0..n {
                a.q[i] = 1e-3 * (i as f64 + 0.5);
                a.qd[i] = -1e-3 * i as f64;
            }
            let mut b = a.clone();
            let (mut f0a, mut f1a) = (vec![0.5; n], vec![-0.25; n]);
            let (mut f0b, mut f1b) = (f0a.clone(), f1a.clone());
            for _ in 0..100 {
                one.count_step(&mut a);
                run.count_step(&mut b);
            }
            for &acc in &accel {
                std::mem::swap(&mut f0a, &mut f1a);
                one.step_contact(&mut a, &f0a, &mut f1a, [&ro, &di, &sl], acc);
            }
            run.step_contact_run(&mut b, &mut f0b, &mut f1b, [&ro, &di, &sl], &accel);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.q), bits(&b.q), "n = {n}");
            assert_eq!(bits(&a.qd), bits(&b.qd), "n = {n}");
            assert_eq!(
                (bits(&f0a), bits(&f1a)),
                (bits(&f0b), bits(&f1b)),
                "n = {n}"
            );
            assert_eq!(one.since_flush, run.since_flush);
        }
    }

    /// The AVX build of a step gives the same bits as the generic one, and both are
    /// [`StepCoeffs::apply`] mode by mode (any mode count, remainders included).
    #[test]
    fn every_build_of_a_step_is_apply_bit_for_bit() {
        for n in [1usize, 3, 4, 5, 8, 13] {
            let mut basis = ModeBasis::with_capacity(TipCondition::Free, n);
            basis.kappa = (0..n).map(|i| 3.5 + 9.0 * (i * i) as f64).collect();
            let mut p = Propagator::new();
            p.prepare(&basis, 2e-3, 0.1, 5e-5);
            let coeffs: Vec<StepCoeffs> = basis
                .kappa
                .iter()
                .map(|&k| StepCoeffs::new(k / 2e-3, 0.1, 5e-5))
                .collect();
            let q0: Vec<f64> = (0..n).map(|i| 1e-3 * (i as f64 + 0.3).sin()).collect();
            let v0: Vec<f64> = (0..n).map(|i| 0.7 * (i as f64 * 1.7).cos()).collect();
            let f0: Vec<f64> = (0..n).map(|i| 40.0 * (i as f64 - 2.2)).collect();
            let f1: Vec<f64> = (0..n).map(|i| -13.0 * (i as f64 + 0.9)).collect();
            let (mut q, mut v) = (q0.clone(), v0.clone());
            step_rows(&p.rows, &mut q, &mut v, &f0, &f1);
            for i in 0..n {
                let (qe, ve) = coeffs[i].apply(q0[i], v0[i], f0[i], f1[i]);
                assert_eq!(
                    (q[i].to_bits(), v[i].to_bits()),
                    (qe.to_bits(), ve.to_bits())
                );
            }
            // The fused turning-frame step: the same as the forcing written first.
            // The last mode unforced and tiny: a flush sets it to zero.
            let ro: Vec<f64> = (0..n)
                .map(|i| {
                    if i + 1 < n {
                        0.3 / (i as f64 + 1.0)
                    } else {
                        0.0
                    }
                })
                .collect();
            let theta_dd = -412.5;
            let f_turn: Vec<f64> = ro.iter().map(|r| -(theta_dd * r)).collect();
            let (mut qe, mut ve) = (q0.clone(), v0.clone());
            step_rows(&p.rows, &mut qe, &mut ve, &f0, &f_turn);
            let mut state = ModalState {
                q: q0.clone(),
                qd: v0.clone(),
            };
            let mut f1_out = vec![0.0; n];
            p.step_turning(&mut state, &f0, &mut f1_out, &ro, theta_dd);
            assert_eq!((&state.q, &state.qd, &f1_out), (&qe, &ve, &f_turn));
            // The fused contact step: likewise.
            let di: Vec<f64> = (0..n).map(|i| 0.05 * (i as f64 * 0.9).sin()).collect();
            let sl: Vec<f64> = (0..n).map(|i| -0.02 * (i as f64 + 0.4)).collect();
            let (ddd, add) = (3.7e3, -1.1e2);
            let f_contact: Vec<f64> = (0..n)
                .map(|i| -(theta_dd * ro[i] + ddd * di[i] + add * sl[i]))
                .collect();
            let (mut qe, mut ve) = (q0.clone(), v0.clone());
            step_rows(&p.rows, &mut qe, &mut ve, &f0, &f_contact);
            let mut state = ModalState {
                q: q0.clone(),
                qd: v0.clone(),
            };
            p.step_contact(
                &mut state,
                &f0,
                &mut f1_out,
                [&ro, &di, &sl],
                [theta_dd, ddd, add],
            );
            assert_eq!((&state.q, &state.qd, &f1_out), (&qe, &ve, &f_contact));
            assert_ne!(f_contact, f_turn);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                let (mut qa, mut va) = (q0.clone(), v0.clone());
                // SAFETY: AVX is available (checked just above).
                unsafe { step_rows_avx(&p.rows, &mut qa, &mut va, &f0, &f1) };
                assert_eq!(qa, q);
                assert_eq!(va, v);
            }
        }
    }
}
