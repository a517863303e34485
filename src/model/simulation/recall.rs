//! Equilibria recalled instead of solved again.
//!
//! An equilibrium is a function of the base (position, angle, rest shape) and of the contact
//! (surface, contact point, friction law), and what the run-time solve returns a function of its
//! start and iteration limit as well. A whisker that whisks periodically against obstacles at
//! rest meets the same problems every cycle — the drive repeats, the knots fall on the step grid
//! and events are located to absolute times — so its solves are remembered, failures included,
//! and a problem met again is answered from memory. With the base only turning and nothing else
//! moving, the rates of a remembered solution are remembered per unit turning rate (they are
//! linear in the motion); otherwise they are computed for the motion at hand.
//!
//! The same problem means: the same base position and rest shape, the same contact point, side
//! and orientation; base angle, surface, friction coefficient and, for a stuck contact, the
//! place where it stuck within [`ANGLE_TOL_RAD`] ([`MU_TOL`] for μ; these differ by round-off
//! from cycle to cycle); the same start, to [`START_TOL`]; and a solve allowed at least the
//! iterations of a remembered success (at most those of a remembered failure) — so the answer
//! is the one Newton gives from that start. Away from folds the solution moves by ~1e-11 of the
//! load within these bounds, below the solver's own remainder. Near a fold, where the solution
//! is ill-determined anyway, recalling changes the results no more than moving Newton's starts
//! by 1e-9 does (BENCHMARKS.md, eighth session).
//!
//! Fixed size, reserved with the whisker (`simulation.recall_equilibria` entries, written as
//! they are first used: a whisker that touches little uses little memory): sets of [`WAYS`]
//! entries, chosen by a hash of the base angle, the contact's kind, its surface's position and
//! μ; the entry of a set least recently stored or recalled is replaced first. A search reads
//! the set's compact tags and only the entry whose tag matches.

use std::borrow::Cow;

use crate::model::prefetch::prefetch;
use crate::model::rounding::floor_i64;
use crate::model::statics::{
    self, Clamp, ContactSpec, Friction, Motion, Rates, Solution, StaticsError, Surface, Unknowns,
    WhiskerPoint,
};

/// Entries per set.
pub const WAYS: usize = 8;
/// Base angles (surface coordinates, anchors of stuck contacts) closer than this belong to the
/// same problem [rad; reduced length]. Cycle to cycle the base angles differ by 1e-16–1e-10.
pub const ANGLE_TOL_RAD: f64 = 1e-12;
/// Largest distance of a start from the start a remembered solution was solved from that
/// recalls it (relative to the load in m₀ and F, absolute in σ_c). Cycle to cycle the track's
/// starts differ by 1e-12–1e-9; the solutions Newton reaches from starts this close differ by
/// its remainder.
pub const START_TOL: f64 = 1e-8;
/// Friction coefficients closer than this belong to the same problem. Only the homotopy that
/// slips a stuck contact through a fold asks for one other than the obstacle's own (from μ' =
/// |T|/N there, which the fold makes ill-determined to ~1e-12, up to μ), and its last solve
/// is at the obstacle's μ exactly: the steps between are starts.
pub const MU_TOL: f64 = 1e-9;
/// Width of the bins of friction coefficient that index the sets.
const MU_BIN: f64 = 1e-6;
/// Width of the bins of surface position that index the sets (reduced).
const SURFACE_BIN: f64 = 1e-9;
/// Width of the angle bins that index the sets [rad].
const BIN_RAD: f64 = 1e-11;
// A problem within the tolerance lies in its own bin or the next one (`lookup`).
const _: () = assert!(2.0 * ANGLE_TOL_RAD < BIN_RAD);
/// Smallest load the distance of two unknowns is relative to (reduced; the track's moment
/// floor, κ ≈ 0.3 /m on a 3 cm whisker).
const LOAD_FLOOR: f64 = 0.01;

/// What a search reads of an entry first (the entries themselves are ~700 bytes each, and the
/// tables of a large array do not fit in the caches): a set's tags lie together (32 bytes
/// each), and only an entry whose tag matches is read.
#[derive(Debug, Clone, Copy)]
struct Tag {
    /// The entry's base angle (NaN: no entry).
    angle: f64,
    /// [`exact_key`] of the entry's problem.
    key: u64,
    /// When last stored or recalled (0: no entry yet).
    stamp: u64,
    /// Where the entry lies in [`Recall::entries`] (once it has one).
    slot: u32,
}

/// No way.
const NO_WAY: u32 = u32::MAX;

const EMPTY: Tag = Tag {
    angle: f64::NAN,
    key: 0,
    stamp: 0,
    slot: 0,
};

/// A hash of what two problems must share exactly to be the same ([`same_base`] and
/// [`same_contact`] but for their tolerances): equal problems have equal keys (a signed zero
/// counts as zero, as `==` has it).
fn exact_key(clamp: &Clamp, spec: &ContactSpec) -> u64 {
    let bits = |x: f64| (x + 0.0).to_bits();
    let friction = match spec.friction {
        Friction::Slide { dir } => bits(dir),
        Friction::Stick { .. } => 1,
    };
    let surface = match spec.surface {
        Surface::Point { .. } => 1,
        Surface::Line { .. } => 2,
        Surface::Circle { .. } => 3,
    } + 4 * u64::from(spec.at == WhiskerPoint::Tip);
    let mut h = surface;
    for part in [
        bits(clamp.base[0]),
        bits(clamp.base[1]),
        bits(clamp.curvature),
        bits(clamp.sigma_tip),
        bits(spec.side),
        bits(spec.orient),
        friction,
    ] {
        h = (h ^ part).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
    h ^ (h >> 29)
}

#[derive(Debug, Clone)]
struct Entry {
    clamp: Clamp,
    spec: ContactSpec,
    start: Unknowns,
    /// [`load_of`] the start, computed once.
    start_load: f64,
    /// Solved with the continuation's iterations: a success then holds for a full solve from
    /// the same start too, a failure only for another continuation.
    continued: bool,
    /// What the solve returned: its failures come back too (a homotopy's step too long, a
    /// bisection's probe past the end of a branch).
    sol: Result<Solution, StaticsError>,
    /// Whether the equilibrium, touching obstacle `.0`, enters another obstacle or the same
    /// one elsewhere (obstacles at rest), once computed.
    touches: Option<(usize, bool)>,
    /// The solution's rates when the base turns at 1 rad/s and nothing else moves, once
    /// computed (rates are linear in the motion).
    turning: Option<Rates>,
    /// The way looked up (or stored) right after this one, the last time, and its slot
    /// ([`NO_WAY`]: none): whisk after whisk the problems come in the same order. Kept with
    /// the entry, which the lookup has just read, so that finding the next one waits for no
    /// other memory.
    next: (u32, u32),
}

/// Remembered solves of one whisker.
#[derive(Debug, Default)]
pub struct Recall {
    /// The entries in the order they were first stored: reserved at start and filled as the
    /// whisker meets problems (memory not yet written costs none, and a whisker that never
    /// touches anything has an empty table); pushes stay within the reservation.
    entries: Vec<Entry>,
    tags: Vec<Tag>,
    sets: usize,
    clock: u64,
    hits: u64,
    solves: u64,
    /// The entry last recalled or stored: the second-contact check of a knot asks for the
    /// entry of the solution just returned, and looks here first.
    last: Option<usize>,
}

/// The load of `a` that [`distance_with`] is relative to: |F| or |m₀|, at least [`LOAD_FLOOR`].
fn load_of(a: &Unknowns) -> f64 {
    a.force[0].hypot(a.force[1]).max(a.m0.abs()).max(LOAD_FLOOR)
}

/// How far apart two sets of unknowns are: relative to the load of `a` in m₀ and F
/// ([`load_of`], which an entry keeps for its start), absolute in σ_c.
#[inline]
fn distance_with(a: &Unknowns, load: f64, b: &Unknowns) -> f64 {
    let dl = (a.m0 - b.m0)
        .abs()
        .max((a.force[0] - b.force[0]).abs())
        .max((a.force[1] - b.force[1]).abs());
    (dl / load).max((a.sigma - b.sigma).abs())
}

/// Whether two contacts are the same problem: equal but for where the surface lies and where a
/// stuck contact stuck, which may differ by [`ANGLE_TOL_RAD`] (a surface moved onto the
/// whisker at a landing, and event locations, differ by round-off from cycle to cycle).
fn same_contact(a: &ContactSpec, b: &ContactSpec) -> bool {
    let friction = match (a.friction, b.friction) {
        (
            Friction::Stick {
                anchor: a0,
                sigma: s0,
            },
            Friction::Stick {
                anchor: a1,
                sigma: s1,
            },
        ) => near(a0, a1) && near(s0, s1),
        (x, y) => x == y,
    };
    friction
        && a.at == b.at
        && (a.mu - b.mu).abs() <= MU_TOL
        && a.side == b.side
        && a.orient == b.orient
        && same_surface(&a.surface, &b.surface)
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= ANGLE_TOL_RAD
}

fn near2(a: [f64; 2], b: [f64; 2]) -> bool {
    near(a[0], b[0]) && near(a[1], b[1])
}

fn same_surface(a: &Surface, b: &Surface) -> bool {
    match (a, b) {
        (Surface::Point { p }, Surface::Point { p: q }) => near2(*p, *q),
        (
            Surface::Line { p, d, n },
            Surface::Line {
                p: p1,
                d: d1,
                n: n1,
            },
        ) => near2(*p, *p1) && near2(*d, *d1) && near2(*n, *n1),
        (Surface::Circle { c, r }, Surface::Circle { c: c1, r: r1 }) => {
            near2(*c, *c1) && near(*r, *r1)
        }
        _ => false,
    }
}

fn same_base(a: &Clamp, b: &Clamp) -> bool {
    (a.angle - b.angle).abs() <= ANGLE_TOL_RAD
        && a.base == b.base
        && a.curvature == b.curvature
        && a.sigma_tip == b.sigma_tip
}

impl Clone for Recall {
    /// A copy with the same reservation (a derived clone would reserve only what is filled,
    /// and the copy's stores would then allocate).
    fn clone(&self) -> Self {
        let mut entries = Vec::with_capacity(self.tags.len());
        entries.extend_from_slice(&self.entries);
        Self {
            entries,
            tags: self.tags.clone(),
            sets: self.sets,
            clock: self.clock,
            hits: self.hits,
            solves: self.solves,
            last: self.last,
        }
    }
}

impl Recall {
    /// Room for `capacity` equilibria (rounded up to whole sets; 0: nothing is remembered).
    pub fn with_capacity(capacity: usize) -> Self {
        let sets = capacity.div_ceil(WAYS);
        Self {
            entries: Vec::with_capacity(sets * WAYS),
            tags: vec![EMPTY; sets * WAYS],
            sets,
            clock: 0,
            hits: 0,
            solves: 0,
            last: None,
        }
    }

    /// Forgets everything (keeps the room).
    pub fn clear(&mut self) {
        self.entries.clear();
        self.tags.fill(EMPTY);
        self.last = None;
    }

    /// Problems answered from memory, and problems solved, so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.hits, self.solves)
    }

    /// The set of a problem: its angle bin, the kind of its contact and where its surface lies,
    /// hashed (problems cluster in angle — an event's iterates, the solves at the event, a
    /// landing's steps — and would crowd one set). `parts` = [`Self::set_parts`] of its
    /// contact.
    fn set_of(&self, angle: f64, (kind, parts): (u64, [u64; 3])) -> usize {
        let bin = floor_i64(angle / BIN_RAD) as u64;
        let mut h = bin ^ (kind << 56);
        for part in parts {
            h = (h ^ part).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
        // The bits of a product depend only on the factors' bits below them: the set was read
        // from the middle bits, blind to the contact's kind (in the high bits), so the laws met
        // at one angle shared one set. The high bits are folded down first (splitmix64's
        // finalizer).
        let mut z = h;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z % self.sets as u64) as usize
    }

    /// What [`Self::set_of`] hashes of a contact besides the angle: its kind, and where its
    /// surface lies and its friction coefficient, in bins.
    fn set_parts(spec: &ContactSpec) -> (u64, [u64; 3]) {
        let kind = match spec.friction {
            Friction::Slide { dir } if dir > 0.0 => 1,
            Friction::Slide { .. } => 2,
            Friction::Stick { .. } => 3,
        } + 4 * u64::from(spec.at == WhiskerPoint::Tip);
        // Where the surface lies, coarsely (a landing moves it onto the whisker and back, in
        // steps, at one base angle): two problems within the tolerance fall in different bins
        // one time in ~10³, and are solved then.
        let at = match spec.surface {
            Surface::Point { p } | Surface::Line { p, .. } | Surface::Circle { c: p, .. } => p,
        };
        let place = |x: f64| floor_i64(x / SURFACE_BIN) as u64;
        // And its friction coefficient (the fold homotopy's steps, at one angle on one surface).
        let mu = floor_i64(spec.mu / MU_BIN) as u64;
        (kind, [place(at[0]), place(at[1]), mu])
    }

    /// The entry, among those that may hold the problem of `spec` at `clamp` (its angle's
    /// sets, within the tolerance either side; `key` its [`exact_key`]), for that problem that
    /// also satisfies `pred`.
    fn find(
        &self,
        key: u64,
        clamp: &Clamp,
        spec: &ContactSpec,
        pred: impl Fn(&Entry) -> bool,
    ) -> Option<usize> {
        if self.sets == 0 {
            return None;
        }
        let parts = Self::set_parts(spec);
        let lo = self.set_of(clamp.angle - ANGLE_TOL_RAD, parts);
        let hi = self.set_of(clamp.angle + ANGLE_TOL_RAD, parts);
        let sets = [lo, hi];
        let sets = if lo == hi { &sets[..1] } else { &sets[..] };
        sets.iter()
            .flat_map(|&s| s * WAYS..(s + 1) * WAYS)
            .find(|&i| self.way_holds(i, key, clamp, spec, &pred))
    }

    /// Whether way `i` holds the problem of `spec` at `clamp` (`key` its [`exact_key`]) and
    /// its entry satisfies `pred`.
    #[inline]
    fn way_holds(
        &self,
        i: usize,
        key: u64,
        clamp: &Clamp,
        spec: &ContactSpec,
        pred: impl Fn(&Entry) -> bool,
    ) -> bool {
        let t = &self.tags[i];
        // The tag rules out (nearly) every other problem without reading its entry.
        t.stamp != 0 && t.key == key && (t.angle - clamp.angle).abs() <= ANGLE_TOL_RAD && {
            let e = &self.entries[t.slot as usize];
            same_base(&e.clamp, clamp) && same_contact(&e.spec, spec) && pred(e)
        }
    }

    /// The way that followed the last one the previous time, if it holds the problem of
    /// `spec` at `clamp` and satisfies `pred` (the test of [`Self::find`]): periodic whisking
    /// meets its problems in the same order, and this answers nine lookups in ten without a
    /// search. Where two entries both answer (tolerances chain; rarely) it may pick another
    /// than the search would, and it may answer a problem the search misses because it fell
    /// in the neighbouring bin of surface position: answers as good, by the same tests.
    fn predicted(
        &self,
        key: u64,
        clamp: &Clamp,
        spec: &ContactSpec,
        pred: impl Fn(&Entry) -> bool,
    ) -> Option<usize> {
        let c = self.entries[self.tags[self.last?].slot as usize].next.0 as usize;
        (c < self.tags.len() && self.way_holds(c, key, clamp, spec, pred)).then_some(c)
    }

    /// Way `i` is the one looked up or stored now: it follows the last one. The way that
    /// followed `i` the previous time is asked for from memory now, its tag and entry: the
    /// whisker's next lookup, a knot later, is most likely of it ([`Self::predicted`]), and a
    /// large array's tables are far larger than the caches (without the hint that lookup
    /// waited for main memory, ~15 % of the time against a wall).
    fn follow(&mut self, i: usize) {
        let slot = self.tags[i].slot;
        if let Some(p) = self.last {
            self.entries[self.tags[p].slot as usize].next = (i as u32, slot);
        }
        self.last = Some(i);
        let (way, next) = self.entries[slot as usize].next;
        if let (Some(t), Some(e)) = (self.tags.get(way as usize), self.entries.get(next as usize)) {
            prefetch(t);
            prefetch(e);
        }
    }

    /// The slot of the entry that answers this problem from `start`, if any (then the last
    /// to be replaced).
    fn lookup(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        start: &Unknowns,
        continued: bool,
    ) -> Option<usize> {
        let answers = |e: &Entry| {
            distance_with(&e.start, e.start_load, start) <= START_TOL
                // A solve that converged within the continuation's iterations converges in a
                // full one; one that failed in a full solve fails in a continuation.
                && match e.sol {
                    Ok(_) => e.continued || !continued,
                    Err(_) => !e.continued || continued,
                }
        };
        let key = exact_key(clamp, spec);
        let i = self
            .predicted(key, clamp, spec, answers)
            .or_else(|| self.find(key, clamp, spec, answers))?;
        self.clock += 1;
        self.follow(i);
        // Used again: the last to be replaced.
        self.tags[i].stamp = self.clock;
        Some(self.tags[i].slot as usize)
    }

    fn store(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        start: &Unknowns,
        continued: bool,
        sol: Result<Solution, StaticsError>,
    ) -> Option<usize> {
        if self.sets == 0 {
            return None;
        }
        self.clock += 1;
        let s = self.set_of(clamp.angle, Self::set_parts(spec));
        let ways = s * WAYS..(s + 1) * WAYS;
        let oldest = ways
            .clone()
            .min_by_key(|&i| self.tags[i].stamp)
            .unwrap_or(ways.start);
        let entry = Entry {
            clamp: *clamp,
            spec: *spec,
            start: *start,
            start_load: load_of(start),
            continued,
            sol,
            touches: None,
            turning: None,
            next: (NO_WAY, NO_WAY),
        };
        let slot = if self.tags[oldest].stamp == 0 {
            // A way's first entry: within the reservation (one slot per way).
            self.entries.push(entry);
            self.entries.len() - 1
        } else {
            let slot = self.tags[oldest].slot as usize;
            self.entries[slot] = entry;
            slot
        };
        self.tags[oldest] = Tag {
            angle: clamp.angle,
            key: exact_key(clamp, spec),
            stamp: self.clock,
            slot: slot as u32,
        };
        self.follow(oldest);
        Some(slot)
    }

    /// The entry holding solution `x` of `spec` at `clamp` (as solved or recalled: `x` bit for
    /// bit).
    fn entry_of(&mut self, clamp: &Clamp, spec: &ContactSpec, x: &Unknowns) -> Option<&mut Entry> {
        let holds = |e: &Entry| {
            e.sol.as_ref().is_ok_and(|sol| sol.x == *x)
                && same_base(&e.clamp, clamp)
                && same_contact(&e.spec, spec)
        };
        // Usually the entry just recalled or stored (the same test as the search's).
        let i = match self.last {
            Some(i) if holds(&self.entries[self.tags[i].slot as usize]) => i,
            _ => self.find(exact_key(clamp, spec), clamp, spec, |e| {
                e.sol.as_ref().is_ok_and(|sol| sol.x == *x)
            })?,
        };
        Some(&mut self.entries[self.tags[i].slot as usize])
    }

    /// Whether the remembered equilibrium `x` of `spec` at `clamp`, touching `obstacle`, enters
    /// another obstacle (see `touches_another`), if known. Valid while the obstacles are at
    /// rest.
    pub fn touches(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        x: &Unknowns,
        obstacle: usize,
    ) -> Option<bool> {
        let e = self.entry_of(clamp, spec, x)?;
        e.touches.filter(|t| t.0 == obstacle).map(|t| t.1)
    }

    /// Remembers [`Self::touches`] for equilibrium `x`, if it is remembered.
    pub fn note_touches(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        x: &Unknowns,
        obstacle: usize,
        touches: bool,
    ) {
        if let Some(e) = self.entry_of(clamp, spec, x) {
            e.touches = Some((obstacle, touches));
        }
    }

    /// The equilibrium of `spec` at `clamp` from `start`: recalled, or solved with the run-time
    /// integrator (at most the continuation's iterations when `continued`) and remembered.
    pub fn solve(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        start: Unknowns,
        continued: bool,
    ) -> Result<Solution, StaticsError> {
        if let Some(slot) = self.lookup(clamp, spec, &start, continued) {
            self.hits += 1;
            // Copied once, into the caller's result (through an Option it was copied twice).
            return self.entries[slot].sol.clone();
        }
        self.solves += 1;
        let r = Self::solve_new(clamp, spec, start, continued);
        self.store(clamp, spec, &start, continued, r.clone());
        r
    }

    /// [`Self::solve`], with the rates of the solution under `motion`: the solution is lent
    /// from its entry (not copied out). With the base only turning, the rates are the entry's
    /// per unit turning rate, remembered with it (the rates are linear in the motion), scaled;
    /// else computed.
    pub fn solve_with_rates(
        &mut self,
        clamp: &Clamp,
        spec: &ContactSpec,
        start: Unknowns,
        continued: bool,
        motion: &Motion,
    ) -> Result<(Cow<'_, Solution>, Rates), StaticsError> {
        let slot = match self.lookup(clamp, spec, &start, continued) {
            Some(slot) => {
                self.hits += 1;
                slot
            }
            None => {
                self.solves += 1;
                let r = Self::solve_new(clamp, spec, start, continued);
                match self.store(clamp, spec, &start, continued, r.clone()) {
                    Some(slot) => slot,
                    // Nothing is remembered: the rates computed.
                    None => {
                        let sol = r?;
                        let rates = sol.rates(clamp, spec, motion);
                        return Ok((Cow::Owned(sol), rates));
                    }
                }
            }
        };
        let Entry { sol, turning, .. } = &mut self.entries[slot];
        let sol = sol.as_ref().map_err(Clone::clone)?;
        let rates = if motion.base_velocity != [0.0, 0.0] || motion.surface_velocity != [0.0, 0.0] {
            sol.rates(clamp, spec, motion)
        } else {
            // As `rates`: per unit turning rate, remembered with the entry.
            let unit = *turning.get_or_insert_with(|| {
                let turning = Motion {
                    angle_rate: 1.0,
                    ..Motion::default()
                };
                sol.rates(clamp, spec, &turning)
            });
            unit.scaled(motion.angle_rate)
        };
        Ok((Cow::Borrowed(sol), rates))
    }

    fn solve_new(
        clamp: &Clamp,
        spec: &ContactSpec,
        start: Unknowns,
        continued: bool,
    ) -> Result<Solution, StaticsError> {
        if continued {
            statics::solve_runtime_continued(clamp, spec, start)
        } else {
            statics::solve_runtime(clamp, spec, start)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::statics::{Surface, WhiskerPoint};

    /// A straight whisker along x pushed down by a point above it, 70 % of the way out.
    fn problem(angle: f64) -> (Clamp, ContactSpec, Unknowns) {
        let clamp = Clamp {
            base: [0.0, 0.0],
            angle,
            curvature: 0.1,
            sigma_tip: 0.95,
        };
        let spec = ContactSpec {
            surface: Surface::Point { p: [0.7, 0.08] },
            at: WhiskerPoint::Interior,
            mu: 0.3,
            friction: Friction::Slide { dir: 1.0 },
            side: 1.0,
            orient: 1.0,
        };
        let start = Unknowns {
            m0: 0.0,
            force: [0.0, 0.0],
            sigma: 0.7,
        };
        (clamp, spec, start)
    }

    #[test]
    fn the_same_problem_is_recalled_and_any_other_solved() {
        let (clamp, spec, start) = problem(0.0);
        let mut r = Recall::with_capacity(64);
        let first = r.solve(&clamp, &spec, start, false).expect("solves");
        assert!(
            first.x.force[1].abs() > 1e-3,
            "the point deflects the whisker"
        );
        assert_eq!(r.counts(), (0, 1));
        assert_eq!(r.solve(&clamp, &spec, start, false).unwrap(), first);
        assert_eq!(r.counts(), (1, 1));
        // A continuation (fewer iterations) might stop where the full solve went on: solved.
        assert_eq!(r.solve(&clamp, &spec, start, true).unwrap(), first);
        assert_eq!(r.counts(), (1, 2));

        // Within the angle tolerance: recalled, and a fresh solve agrees to ~1e-11 of the load.
        let near = Clamp {
            angle: 0.6 * ANGLE_TOL_RAD,
            ..clamp
        };
        assert_eq!(r.solve(&near, &spec, start, false).unwrap(), first);
        assert_eq!(r.counts(), (2, 2));
        let fresh = statics::solve_runtime(&near, &spec, start).unwrap();
        assert!(
            distance_with(&fresh.x, load_of(&fresh.x), &first.x) < 1e-10,
            "{:?} vs {:?}",
            fresh.x,
            first.x
        );

        // Another angle, another start, another contact, another base: solved.
        let other = Clamp {
            angle: 1e-9,
            ..clamp
        };
        let moved = r.solve(&other, &spec, start, false).unwrap();
        assert_ne!(moved, first);
        assert_eq!(moved, statics::solve_runtime(&other, &spec, start).unwrap());
        let nudged = Unknowns {
            sigma: 0.7 + 1e-6,
            ..start
        };
        r.solve(&clamp, &spec, nudged, false).unwrap();
        let sticks = ContactSpec {
            friction: Friction::Stick {
                anchor: first.slip,
                sigma: first.x.sigma,
            },
            ..spec
        };
        r.solve(&clamp, &sticks, first.x, false).unwrap();
        let shifted = Clamp {
            base: [1e-12, 0.0],
            ..clamp
        };
        r.solve(&shifted, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (2, 6));
    }

    #[test]
    fn a_continuation_answers_a_full_solve_from_its_start() {
        let (clamp, spec, start) = problem(0.0);
        let mut r = Recall::with_capacity(64);
        let cont = r
            .solve(&clamp, &spec, start, true)
            .expect("converges in few iterations");
        assert_eq!(r.solve(&clamp, &spec, start, false).unwrap(), cont);
        assert_eq!(r.solve(&clamp, &spec, start, true).unwrap(), cont);
        assert_eq!(r.counts(), (2, 1));
    }

    #[test]
    fn a_stuck_contact_is_the_same_only_where_it_stuck() {
        let (_, spec, _) = problem(0.0);
        let at = |anchor: f64| ContactSpec {
            friction: Friction::Stick { anchor, sigma: 0.7 },
            ..spec
        };
        assert!(same_contact(&at(0.5), &at(0.5 + 0.5 * ANGLE_TOL_RAD)));
        assert!(!same_contact(&at(0.5), &at(0.5 + 1e-6)));
        assert!(!same_contact(&at(0.5), &spec));
        let back = ContactSpec {
            friction: Friction::Slide { dir: -1.0 },
            ..spec
        };
        assert!(!same_contact(&spec, &back));
    }

    #[test]
    fn without_room_nothing_is_remembered_and_clear_forgets() {
        let (clamp, spec, start) = problem(0.0);
        let mut none = Recall::with_capacity(0);
        none.solve(&clamp, &spec, start, false).unwrap();
        none.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(none.counts(), (0, 2));
        let mut r = Recall::with_capacity(8);
        r.solve(&clamp, &spec, start, false).unwrap();
        r.clear();
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (0, 2));
    }

    #[test]
    fn the_problems_of_a_whisk_spread_over_the_sets() {
        // Base angles of knots every 150 µs along an 8 Hz whisk, each met with four contact
        // laws (sliding either way, stuck, at the tip: a knot, its events, its transitions):
        // neighbouring problems and problems at one angle, which a hash that drops some of its
        // parts crowds into few sets. Half the table's room; the second pass recalls them.
        let mut r = Recall::with_capacity(2048);
        let angles: Vec<f64> = (0..256)
            .map(|k| -0.44 + 0.785 * (std::f64::consts::TAU * 8.0 * 150e-6 * k as f64).sin())
            .collect();
        let laws = |spec: ContactSpec| {
            [
                spec,
                ContactSpec {
                    friction: Friction::Slide { dir: -1.0 },
                    ..spec
                },
                ContactSpec {
                    friction: Friction::Stick {
                        anchor: 0.1,
                        sigma: 0.7,
                    },
                    ..spec
                },
                ContactSpec {
                    at: WhiskerPoint::Tip,
                    ..spec
                },
            ]
        };
        for _ in 0..2 {
            for &a in &angles {
                let (clamp, spec, start) = problem(a);
                for spec in laws(spec) {
                    let _ = r.solve(&clamp, &spec, start, false);
                }
            }
        }
        let (hits, solves) = r.counts();
        assert_eq!(hits + solves, 2048);
        assert!(hits >= 1000, "{hits} of 1024 recalled the second time");
    }

    #[test]
    fn a_signed_zero_is_the_same_problem_and_a_copy_keeps_its_room() {
        let (clamp, spec, start) = problem(0.0);
        let mut r = Recall::with_capacity(64);
        let first = r.solve(&clamp, &spec, start, false).unwrap();
        let negative = Clamp {
            base: [-0.0, -0.0],
            ..clamp
        };
        assert_eq!(r.solve(&negative, &spec, start, false).unwrap(), first);
        assert_eq!(r.counts(), (1, 1));
        // A copy stores within its reservation (no allocation in the loop).
        let copy = r.clone();
        assert!(copy.entries.capacity() >= copy.tags.len());
        assert_eq!(copy.tags.len(), 64);
    }

    #[test]
    fn a_full_set_forgets_its_oldest_entry() {
        // One set: every angle maps to it.
        let mut r = Recall::with_capacity(WAYS);
        let angles: Vec<f64> = (0..=WAYS).map(|i| 1e-3 * i as f64).collect();
        for &a in &angles {
            let (clamp, spec, start) = problem(a);
            r.solve(&clamp, &spec, start, false).unwrap();
        }
        assert_eq!(r.counts(), (0, WAYS as u64 + 1));
        let (clamp, spec, start) = problem(angles[WAYS]);
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (1, WAYS as u64 + 1), "the newest is kept");
        let (clamp, spec, start) = problem(angles[0]);
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (1, WAYS as u64 + 2), "the oldest was replaced");
    }

    #[test]
    fn a_recalled_entry_is_kept_over_one_stored_before_it() {
        let mut r = Recall::with_capacity(WAYS);
        let angles: Vec<f64> = (0..=WAYS).map(|i| 1e-3 * i as f64).collect();
        for &a in &angles[..WAYS] {
            let (clamp, spec, start) = problem(a);
            r.solve(&clamp, &spec, start, false).unwrap();
        }
        let (clamp, spec, start) = problem(angles[0]);
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (1, WAYS as u64));
        let (clamp, spec, start) = problem(angles[WAYS]);
        r.solve(&clamp, &spec, start, false).unwrap();
        let (clamp, spec, start) = problem(angles[0]);
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(r.counts(), (2, WAYS as u64 + 1), "used again, kept");
        let (clamp, spec, start) = problem(angles[1]);
        r.solve(&clamp, &spec, start, false).unwrap();
        assert_eq!(
            r.counts(),
            (2, WAYS as u64 + 2),
            "the least recently used went"
        );
    }

    /// A landing moves the surface onto the whisker and back in steps, all at one base angle:
    /// the steps spread over the table instead of crowding one set, and a surface within the
    /// tolerance of a remembered one is the same problem.
    #[test]
    fn problems_at_one_angle_on_different_surfaces_are_all_kept() {
        let (clamp, spec, start) = problem(0.0);
        let at = |dy: f64| ContactSpec {
            surface: Surface::Point {
                p: [0.7, 0.08 + dy],
            },
            ..spec
        };
        let mut r = Recall::with_capacity(256);
        let steps: Vec<f64> = (0..3 * WAYS)
            .map(|i| 1.234_567e-4 * i as f64 + 3.3e-7)
            .collect();
        for &dy in &steps {
            r.solve(&clamp, &at(dy), start, true).unwrap();
        }
        for &dy in &steps {
            r.solve(&clamp, &at(dy + 0.5 * ANGLE_TOL_RAD), start, true)
                .unwrap();
        }
        let n = steps.len() as u64;
        assert_eq!(r.counts(), (n, n));
        assert!(!same_surface(&at(0.0).surface, &at(1e-9).surface));
    }

    /// With the base only turning, the rates come from the remembered rates per unit turning
    /// rate (they are linear in the motion) and agree with computing them.
    #[test]
    fn rates_of_a_remembered_solution_scale_with_the_turning_rate() {
        let (clamp, spec, start) = problem(0.0);
        let mut r = Recall::with_capacity(64);
        let sol = r.solve(&clamp, &spec, start, false).unwrap();
        for w in [2.0, -0.7, 13.0] {
            let turning = Motion {
                angle_rate: w,
                ..Motion::default()
            };
            let (lent, got) = r
                .solve_with_rates(&clamp, &spec, start, false, &turning)
                .unwrap();
            assert_eq!(*lent, sol, "the remembered solution");
            let want = sol.rates(&clamp, &spec, &turning);
            let pairs = [
                (got.m0, want.m0),
                (got.force[0], want.force[0]),
                (got.force[1], want.force[1]),
                (got.sigma, want.sigma),
                (got.slip, want.slip),
                (got.normal, want.normal),
            ];
            for (g, e) in pairs.into_iter().chain(got.end.into_iter().zip(want.end)) {
                assert!(
                    (g - e).abs() <= 1e-12 * (1.0 + e.abs()),
                    "{g} vs {e} at {w} rad/s"
                );
            }
            assert!(got.m0.abs() > 1e-6, "the contact moves");
        }
        assert_eq!(r.counts(), (3, 1));
        let moving = Motion {
            angle_rate: 2.0,
            base_velocity: [0.1, 0.0],
            ..Motion::default()
        };
        let (_, got) = r
            .solve_with_rates(&clamp, &spec, start, false, &moving)
            .unwrap();
        assert_eq!(got, sol.rates(&clamp, &spec, &moving));
        // Without a memory: solved, and the rates computed.
        let mut none = Recall::with_capacity(0);
        let (lent, got) = none
            .solve_with_rates(&clamp, &spec, start, false, &moving)
            .unwrap();
        assert_eq!((*lent, got), (sol, sol.rates(&clamp, &spec, &moving)));
        // A failure comes back as the solve's error.
        let far = ContactSpec {
            surface: Surface::Point { p: [3.0, 2.0] },
            ..spec
        };
        assert_eq!(
            r.solve_with_rates(&clamp, &far, start, false, &moving)
                .map(|_| ()),
            r.solve(&clamp, &far, start, false).map(|_| ())
        );
    }

    /// Problems met again in the order they were first met are answered by the entry that
    /// followed last time; met in another order, by the search: the right entry either way.
    #[test]
    fn the_problem_that_followed_last_time_is_tried_first_and_checked() {
        let problems: Vec<_> = [0.0, 0.01, 0.02, 0.03].map(problem).into();
        let mut r = Recall::with_capacity(64);
        let first: Vec<_> = problems
            .iter()
            .map(|(c, s, x)| r.solve(c, s, *x, false).unwrap())
            .collect();
        assert_eq!(r.counts(), (0, 4));
        for order in [[0, 1, 2, 3], [0, 2, 1, 3], [3, 2, 1, 0], [0, 1, 2, 3]] {
            for i in order {
                let (c, s, x) = &problems[i];
                assert_eq!(r.solve(c, s, *x, false).unwrap(), first[i], "problem {i}");
            }
        }
        assert_eq!(r.counts(), (16, 4));
        // A start too far from the one remembered: not answered by the entry that followed.
        let (c0, s0, x0) = &problems[0];
        r.solve(c0, s0, *x0, false).unwrap();
        let (c1, s1, x1) = &problems[1];
        let far = Unknowns {
            sigma: x1.sigma + 1e-3,
            ..*x1
        };
        r.solve(c1, s1, far, false).unwrap();
        assert_eq!(r.counts(), (17, 5));
    }

    /// A solve that fails fails again from the same start: remembered, for a continuation
    /// (which stops earlier) after a full solve, not the other way round.
    #[test]
    fn failures_come_back_too() {
        let (clamp, spec, start) = problem(0.0);
        // A point the straight whisker cannot reach: no equilibrium.
        let far = ContactSpec {
            surface: Surface::Point { p: [3.0, 2.0] },
            ..spec
        };
        let mut r = Recall::with_capacity(64);
        let full = r.solve(&clamp, &far, start, false);
        assert!(full.is_err());
        assert_eq!(r.solve(&clamp, &far, start, true), full);
        assert_eq!(r.counts(), (1, 1));
        let mut r = Recall::with_capacity(64);
        let cont = r.solve(&clamp, &far, start, true);
        assert!(cont.is_err());
        r.solve(&clamp, &far, start, false).unwrap_err();
        assert_eq!(
            r.counts(),
            (0, 2),
            "a full solve may get further than a continuation"
        );
    }
}
