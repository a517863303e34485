//! Basis changes remembered instead of derived again.
//!
//! A whisker whisking periodically changes its basis at the same events every cycle, between the
//! same two bases to the bit: the contact position at an event comes from a recalled equilibrium,
//! and the bases between events are table nodes. What a change derives from the two bases alone —
//! the new basis read from the table, the overlap matrix of the projection (eq 35), the step
//! coefficients and the projections of the static shapes — is a pure function of their tip
//! conditions and ε, so it is kept, keyed by those exactly, and read back: the same numbers as
//! deriving them again. What depends on the instant (the state's projection, the quasi-static
//! jump's) is computed at every change.
//!
//! Fixed size, reserved with the whisker (`SimParams::recall_basis_changes` changes of `n`
//! modes, ~2 KB each at 8 modes); the change least recently used is replaced first.

use crate::model::dynamics::ROWS;
use crate::model::modes::{ModeBasis, ShapeTuple, TipCondition};

use super::drift::ShapeProjections;

/// The two bases of a change: tip condition and ε (bits) of each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChangeKey {
    from: (TipCondition, u64),
    to: (TipCondition, u64),
}

impl ChangeKey {
    /// The change from `from` to the basis of condition `cond` at `eps`.
    pub fn new(from: &ModeBasis, cond: TipCondition, eps: f64) -> Self {
        Self {
            from: (from.condition, from.eps.to_bits()),
            to: (cond, eps.to_bits()),
        }
    }
}

/// What a remembered change keeps besides its vectors.
#[derive(Debug, Clone, Copy)]
struct Meta {
    key: Option<ChangeKey>,
    /// When last stored or used.
    stamp: u64,
    condition: TipCondition,
    eps: f64,
    phi_d: crate::model::dynamics::profile::StaticShape,
    phi_a: crate::model::dynamics::profile::StaticShape,
    m1: [f64; 2],
}

/// The remembered basis changes of one whisker with `n` modes. Vectors of fixed length, written
/// in place: no allocation after [`BasisChanges::new`] (a clone too has them all).
#[derive(Debug, Clone)]
pub(crate) struct BasisChanges {
    n: usize,
    meta: Vec<Meta>,
    /// Per change: the new basis' `at_eps` then `at_base` (2n).
    tuples: Vec<ShapeTuple>,
    /// Per change: κ (n), the overlap (n², new-major as `reproject` reads it), the step
    /// coefficient rows (`ROWS`·n), then the translation, rotation, displacement
    /// and slope projections (4n).
    reals: Vec<f64>,
    clock: u64,
    hits: u64,
    misses: u64,
}

impl BasisChanges {
    /// Room for `capacity` changes between bases of `n` modes.
    pub fn new(capacity: usize, n: usize) -> Self {
        let empty = Meta {
            key: None,
            stamp: 0,
            condition: TipCondition::Free,
            eps: f64::NAN,
            phi_d: Default::default(),
            phi_a: Default::default(),
            m1: [0.0; 2],
        };
        Self {
            n,
            meta: vec![empty; capacity],
            tuples: vec![ShapeTuple::default(); capacity * 2 * n],
            reals: vec![0.0; capacity * Self::stride(n)],
            clock: 0,
            hits: 0,
            misses: 0,
        }
    }

    fn stride(n: usize) -> usize {
        n + n * n + ROWS * n + 4 * n
    }

    /// Changes answered from memory, and changes derived, so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.hits, self.misses)
    }

    /// The remembered change `key`, if any (then the last to be replaced).
    pub fn find(&mut self, key: ChangeKey) -> Option<usize> {
        let Some(i) = self.meta.iter().position(|m| m.key == Some(key)) else {
            self.misses += 1;
            return None;
        };
        self.clock += 1;
        self.hits += 1;
        self.meta[i].stamp = self.clock;
        Some(i)
    }

    fn reals(&self, i: usize) -> &[f64] {
        let s = Self::stride(self.n);
        &self.reals[i * s..(i + 1) * s]
    }

    /// The new basis of change `i`, into `out` (within its capacity: no allocation).
    pub fn basis_into(&self, i: usize, out: &mut ModeBasis) {
        let (n, m) = (self.n, &self.meta[i]);
        out.condition = m.condition;
        out.eps = m.eps;
        out.kappa.clear();
        out.kappa.extend_from_slice(&self.reals(i)[..n]);
        let t = &self.tuples[i * 2 * n..(i + 1) * 2 * n];
        out.at_eps.clear();
        out.at_eps.extend_from_slice(&t[..n]);
        out.at_base.clear();
        out.at_base.extend_from_slice(&t[n..]);
    }

    /// The overlap matrix of change `i` (n × n, new-major).
    pub fn overlap(&self, i: usize) -> &[f64] {
        let n = self.n;
        &self.reals(i)[n..n + n * n]
    }

    /// The step coefficient rows of the new basis of change `i`.
    pub fn rows(&self, i: usize) -> &[f64] {
        let n = self.n;
        &self.reals(i)[n + n * n..n + n * n + ROWS * n]
    }

    /// The projections on the new basis of change `i`, into `out` (within its capacity).
    pub fn projections_into(&self, i: usize, out: &mut ShapeProjections) {
        let n = self.n;
        let p = &self.reals(i)[n + n * n + ROWS * n..];
        for (k, v) in [
            &mut out.translation,
            &mut out.rotation,
            &mut out.disp,
            &mut out.slope,
        ]
        .into_iter()
        .enumerate()
        {
            v.clear();
            v.extend_from_slice(&p[k * n..(k + 1) * n]);
        }
        let m = &self.meta[i];
        out.phi_d = m.phi_d;
        out.phi_a = m.phi_a;
        out.m1 = m.m1;
    }

    /// Remembers change `key`: its new basis, overlap (n × n), step rows and projections, in
    /// place of the change least recently used. Ignored unless every part has `n` modes.
    pub fn store(
        &mut self,
        key: ChangeKey,
        basis: &ModeBasis,
        overlap: &[f64],
        rows: &[f64],
        proj: &ShapeProjections,
    ) {
        let n = self.n;
        let fits = basis.len() == n
            && overlap.len() == n * n
            && rows.len() == ROWS * n
            && [&proj.translation, &proj.rotation, &proj.disp, &proj.slope]
                .iter()
                .all(|v| v.len() == n);
        if !fits || self.meta.is_empty() {
            return;
        }
        let i = (0..self.meta.len())
            .min_by_key(|&i| self.meta[i].stamp)
            .unwrap_or(0);
        self.clock += 1;
        self.meta[i] = Meta {
            key: Some(key),
            stamp: self.clock,
            condition: basis.condition,
            eps: basis.eps,
            phi_d: proj.phi_d,
            phi_a: proj.phi_a,
            m1: proj.m1,
        };
        let t = &mut self.tuples[i * 2 * n..(i + 1) * 2 * n];
        t[..n].copy_from_slice(&basis.at_eps);
        t[n..].copy_from_slice(&basis.at_base);
        let s = Self::stride(n);
        let r = &mut self.reals[i * s..(i + 1) * s];
        let (kappa, rest) = r.split_at_mut(n);
        kappa.copy_from_slice(&basis.kappa);
        let (ov, rest) = rest.split_at_mut(n * n);
        ov.copy_from_slice(overlap);
        let (rw, rest) = rest.split_at_mut(ROWS * n);
        rw.copy_from_slice(rows);
        for (k, v) in [&proj.translation, &proj.rotation, &proj.disp, &proj.slope]
            .into_iter()
            .enumerate()
        {
            rest[k * n..(k + 1) * n].copy_from_slice(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn basis(cond: TipCondition, eps: f64, n: usize) -> ModeBasis {
        let mut b = ModeBasis::with_capacity(cond, n);
        b.eps = eps;
        for i in 0..n {
            let x = eps + i as f64;
            b.kappa.push(x);
            b.at_eps.push(ShapeTuple {
                v: x,
                dv: -x,
                m: 2.0 * x,
                w: 3.0 * x,
            });
            b.at_base.push(ShapeTuple {
                v: 0.0,
                dv: 0.0,
                m: 4.0 * x,
                w: 5.0 * x,
            });
        }
        b
    }

    fn projections(n: usize, x: f64) -> ShapeProjections {
        let mut p = ShapeProjections::with_capacity(n);
        for v in [
            &mut p.translation,
            &mut p.rotation,
            &mut p.disp,
            &mut p.slope,
        ] {
            v.extend((0..n).map(|i| x + i as f64));
        }
        p.m1 = [x, -x];
        p
    }

    #[test]
    fn a_change_is_read_back_as_stored_and_the_least_used_goes_first() {
        let n = 3;
        let mut c = BasisChanges::new(2, n);
        let from = basis(TipCondition::Pinned, 0.2, n);
        let keys: Vec<ChangeKey> = [0.25, 0.3, 0.35]
            .iter()
            .map(|&e| ChangeKey::new(&from, TipCondition::Clamped, e))
            .collect();
        assert_eq!(c.find(keys[0]), None);
        let to = basis(TipCondition::Clamped, 0.25, n);
        let overlap: Vec<f64> = (0..n * n).map(|k| k as f64 * 0.1).collect();
        let rows: Vec<f64> = (0..ROWS * n).map(|k| -(k as f64)).collect();
        let proj = projections(n, 7.0);
        c.store(keys[0], &to, &overlap, &rows, &proj);
        let i = c.find(keys[0]).expect("stored");
        let mut b = ModeBasis::with_capacity(TipCondition::Free, n);
        c.basis_into(i, &mut b);
        assert_eq!(b, to);
        assert_eq!(c.overlap(i), &overlap[..]);
        assert_eq!(c.rows(i), &rows[..]);
        let mut p = ShapeProjections::with_capacity(n);
        c.projections_into(i, &mut p);
        assert_eq!(
            (&p.translation, &p.slope, p.m1),
            (&proj.translation, &proj.slope, proj.m1)
        );
        // Another ε (by one ulp) is another change.
        let next = f64::from_bits(0.25f64.to_bits() + 1);
        assert_eq!(
            c.find(ChangeKey::new(&from, TipCondition::Clamped, next)),
            None
        );
        // Two more: the first (used since the second was stored) stays, the second goes.
        c.store(keys[1], &to, &overlap, &rows, &proj);
        assert!(c.find(keys[0]).is_some());
        c.store(keys[2], &to, &overlap, &rows, &proj);
        assert!(c.find(keys[0]).is_some() && c.find(keys[2]).is_some());
        assert_eq!(c.find(keys[1]), None);
        assert_eq!(c.counts(), (4, 3));
    }

    #[test]
    fn parts_of_another_size_are_not_kept() {
        let mut c = BasisChanges::new(4, 3);
        let from = basis(TipCondition::Pinned, 0.2, 3);
        let key = ChangeKey::new(&from, TipCondition::Pinned, 0.3);
        let four = basis(TipCondition::Pinned, 0.3, 4);
        c.store(key, &four, &[0.0; 16], &[0.0; 32], &projections(4, 1.0));
        assert_eq!(c.find(key), None);
    }
}
