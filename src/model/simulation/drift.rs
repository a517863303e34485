//! What the dynamics derive from a mode basis (the projections of the rigid motions and of the
//! static contact shapes), and the drift ladder: while a contact slides along the whisker its
//! basis moves between neighbouring nodes of the mode table, with each node's basis, its
//! projections and the overlap matrices to both neighbours computed at start — a drift is then a
//! matrix-vector product instead of a re-projection (eq 35) with modes evaluated off their ε.

use crate::model::dynamics::profile::{Condition, QsProfile, StaticShape};
use crate::model::dynamics::projection::{overlap_matrix, project_profile, BasisRef};
use crate::model::dynamics::{cpu_has_avx, ModalState};
use crate::model::modes::{ModeBasis, ModeError, ModeTable, TipCondition};

/// Projections of the static shapes used by the forcing and the jumps, on one basis.
#[derive(Debug, Clone, Default)]
pub(crate) struct ShapeProjections {
    /// ∫s²·1·V_i (base translation).
    pub translation: Vec<f64>,
    /// ∫s²(1 − s)V_i (base rotation).
    pub rotation: Vec<f64>,
    /// ∫s²φ_d V_i.
    pub disp: Vec<f64>,
    /// ∫s²φ_a V_i.
    pub slope: Vec<f64>,
    /// The static shape of a unit displacement at ε (pinned and clamped; zero when free).
    pub phi_d: StaticShape,
    /// The static shape of a unit slope at ε (clamped; zero otherwise).
    pub phi_a: StaticShape,
    /// `s⁴φ_d''` and `s⁴φ_a''` at the base (their base curvatures per unit amplitude).
    pub m1: [f64; 2],
}

impl ShapeProjections {
    /// Empty vectors with room for `n` modes.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            translation: Vec::with_capacity(n),
            rotation: Vec::with_capacity(n),
            disp: Vec::with_capacity(n),
            slope: Vec::with_capacity(n),
            ..Default::default()
        }
    }

    /// Computes the projections on `basis` (allocation-free once sized).
    pub fn compute(&mut self, basis: BasisRef<'_>) {
        let b = basis.basis;
        let (eps, n) = (b.eps, b.len());
        let (phi_d, phi_a) = match b.condition {
            TipCondition::Free => (StaticShape::default(), StaticShape::default()),
            TipCondition::Pinned => (shape(eps, [(0, 1.0), (2, 0.0)]), StaticShape::default()),
            TipCondition::Clamped => (
                shape(eps, [(0, 1.0), (1, 0.0)]),
                shape(eps, [(0, 0.0), (1, 1.0)]),
            ),
        };
        self.phi_d = phi_d;
        self.phi_a = phi_a;
        self.m1 = [phi_d.tuple(1.0).m, phi_a.tuple(1.0).m];
        for (buf, prof) in [
            (&mut self.translation, QsProfile::rigid(1.0, 0.0)),
            (&mut self.rotation, QsProfile::rigid(1.0, -1.0)),
            (&mut self.disp, QsProfile::with_contact(eps, phi_d)),
            (&mut self.slope, QsProfile::with_contact(eps, phi_a)),
        ] {
            buf.clear();
            buf.resize(n, 0.0);
            project_profile(basis, &prof, buf);
        }
    }

    /// Copies `src` into `self` without allocating (once sized).
    pub fn copy_from(&mut self, src: &Self) {
        for (d, s) in [
            (&mut self.translation, &src.translation),
            (&mut self.rotation, &src.rotation),
            (&mut self.disp, &src.disp),
            (&mut self.slope, &src.slope),
        ] {
            super::copy_vec(d, s);
        }
        self.phi_d = src.phi_d;
        self.phi_a = src.phi_a;
        self.m1 = src.m1;
    }
}

/// The static shape with a clamped base and two conditions (component, value) at ε.
pub(crate) fn shape(eps: f64, at_eps: [(usize, f64); 2]) -> StaticShape {
    StaticShape::from_conditions([
        Condition {
            s: 1.0,
            which: 0,
            value: 0.0,
        },
        Condition {
            s: 1.0,
            which: 1,
            value: 0.0,
        },
        Condition {
            s: eps,
            which: at_eps[0].0,
            value: at_eps[0].1,
        },
        Condition {
            s: eps,
            which: at_eps[1].0,
            value: at_eps[1].1,
        },
    ])
    .expect("static shapes are determined for 0 < ε < 1")
}

/// One whisker's step coefficients at the nodes of a drift ladder, computed on a node's first
/// visit and kept (they depend on the whisker's time scale, so they cannot live in the shared
/// ladder). Sized at start — untouched memory costs nothing — so that filling allocates
/// nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct NodeRows {
    /// Rows of node k at `k·stride..(k + 1)·stride`.
    rows: Vec<f64>,
    filled: Vec<bool>,
    stride: usize,
}

impl NodeRows {
    /// Room for `nodes` nodes of `stride` values each.
    pub fn new(nodes: usize, stride: usize) -> Self {
        Self {
            rows: vec![0.0; nodes * stride],
            filled: vec![false; nodes],
            stride,
        }
    }

    /// The rows kept for node `k`, if any.
    pub fn get(&self, k: usize) -> Option<&[f64]> {
        (self.filled.get(k) == Some(&true)).then(|| &self.rows[k * self.stride..][..self.stride])
    }

    /// Keeps `rows` for node `k` (ignored if they do not fit).
    pub fn keep(&mut self, k: usize, rows: &[f64]) {
        if k < self.filled.len() && rows.len() == self.stride {
            self.rows[k * self.stride..][..self.stride].copy_from_slice(rows);
            self.filled[k] = true;
        }
    }
}

/// The nodes of one mode table with their bases, projections and neighbour overlaps.
#[derive(Debug, Clone)]
pub struct DriftLadder {
    table: ModeTable,
    n: usize,
    bases: Vec<ModeBasis>,
    proj: Vec<ShapeProjections>,
    /// `up[k]`: node k → k + 1, n × n by columns (element (new i, old j) at `j·n + i`, so
    /// that a climb runs over contiguous new modes); `down[k]`: k + 1 → k.
    up: Vec<f64>,
    down: Vec<f64>,
    /// `bounds[k]`: ε halfway between nodes k and k + 1 (what [`Self::nearest_from`] walks).
    bounds: Vec<f64>,
    /// The CPU runs AVX (detected once, when the ladder is built).
    avx: bool,
}

impl DriftLadder {
    /// The ladder of `table` with `n` modes (at most the table's).
    pub fn build(table: &ModeTable, n: usize) -> Result<Self, ModeError> {
        let n = n.min(table.n_modes());
        let nodes = table.nodes();
        let bases: Vec<ModeBasis> = (0..nodes)
            .map(|k| table.basis(table.node_eps(k), n))
            .collect();
        let proj = bases
            .iter()
            .map(|b| {
                let mut p = ShapeProjections::with_capacity(n);
                p.compute(BasisRef::table(b));
                p
            })
            .collect();
        let mut up = vec![0.0; nodes.saturating_sub(1) * n * n];
        let mut down = vec![0.0; nodes.saturating_sub(1) * n * n];
        let mut rows = vec![0.0; n * n];
        for k in 0..nodes.saturating_sub(1) {
            let (a, b) = (BasisRef::table(&bases[k]), BasisRef::table(&bases[k + 1]));
            for (from, to, out) in [(a, b, &mut up), (b, a, &mut down)] {
                overlap_matrix(from, to, &mut rows);
                let cols = &mut out[k * n * n..(k + 1) * n * n];
                for i in 0..n {
                    for j in 0..n {
                        cols[j * n + i] = rows[i * n + j];
                    }
                }
            }
        }
        let bounds = (0..nodes.saturating_sub(1))
            .map(|k| table.node_boundary(k))
            .collect();
        Ok(Self {
            table: table.clone(),
            n,
            bases,
            proj,
            up,
            down,
            bounds,
            avx: cpu_has_avx(),
        })
    }

    /// Modes per node.
    pub fn modes(&self) -> usize {
        self.n
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.bases.len()
    }

    /// Tip condition.
    pub fn condition(&self) -> TipCondition {
        self.table.condition()
    }

    /// The node nearest to `eps`.
    pub fn nearest(&self, eps: f64) -> usize {
        self.table.nearest_node(eps)
    }

    /// [`Self::nearest`], walking from node `k` (a contact drifts by a node or two at a time:
    /// a comparison per node instead of a logarithm).
    #[inline]
    pub fn nearest_from(&self, k: usize, eps: f64) -> usize {
        let mut k = k.min(self.bounds.len());
        while k < self.bounds.len() && eps >= self.bounds[k] {
            k += 1;
        }
        while k > 0 && eps < self.bounds[k - 1] {
            k -= 1;
        }
        k
    }

    /// ε of node `k`.
    pub fn eps(&self, k: usize) -> f64 {
        self.bases[k].eps
    }

    /// The basis at node `k`.
    pub fn basis(&self, k: usize) -> &ModeBasis {
        &self.bases[k]
    }

    /// The projections at node `k`.
    pub(crate) fn projections(&self, k: usize) -> &ShapeProjections {
        &self.proj[k]
    }

    /// Moves `state` from node `from` to node `to` through every node between (each step the
    /// exact overlap of neighbouring bases, as [`crate::model::dynamics::projection::reproject`]
    /// would compute it). `scratch` is a state of the same size.
    pub fn climb(&self, from: usize, to: usize, state: &mut ModalState, scratch: &mut ModalState) {
        let n = self.n;
        debug_assert_eq!(state.len(), n);
        if scratch.len() != n {
            scratch.resize(n);
        }
        let mut k = from;
        while k != to {
            let (m, next) = if to > k {
                (&self.up[k * n * n..(k + 1) * n * n], k + 1)
            } else {
                (&self.down[(k - 1) * n * n..k * n * n], k - 1)
            };
            // Each new mode sums over the old ones in order (the same bits however the sum is
            // laid out); eight modes, the default, with sizes known to the compiler.
            if let (Ok(m), Ok(q), Ok(qd), Ok(oq), Ok(oqd)) = (
                <&[f64; 64]>::try_from(m),
                <&[f64; 8]>::try_from(&state.q[..]),
                <&[f64; 8]>::try_from(&state.qd[..]),
                <&mut [f64; 8]>::try_from(&mut scratch.q[..]),
                <&mut [f64; 8]>::try_from(&mut scratch.qd[..]),
            ) {
                mat_vec_8_pair(self.avx, m, [q, qd], [oq, oqd]);
            } else {
                for (v, out) in [(&state.q, &mut scratch.q), (&state.qd, &mut scratch.qd)] {
                    out.fill(0.0);
                    for (j, col) in m.chunks_exact(n).enumerate() {
                        for (o, c) in out.iter_mut().zip(col) {
                            *o += c * v[j];
                        }
                    }
                }
            }
            std::mem::swap(state, scratch);
            k = next;
        }
    }
}

/// [`mat_vec_8`] of both vectors, in the AVX build when `avx` (the CPU runs it).
#[inline]
fn mat_vec_8_pair(avx: bool, m: &[f64; 64], v: [&[f64; 8]; 2], out: [&mut [f64; 8]; 2]) {
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: the caller detected AVX on this CPU.
        return unsafe { mat_vec_8_pair_avx(m, v, out) };
    }
    let _ = avx;
    let [o0, o1] = out;
    mat_vec_8(m, v[0], o0);
    mat_vec_8(m, v[1], o1);
}

/// [`mat_vec_8`] of both vectors, compiled for AVX: the same multiplications and additions
/// in the same order, four lanes at a time instead of two (no fused multiply-add: the same
/// bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn mat_vec_8_pair_avx(m: &[f64; 64], v: [&[f64; 8]; 2], out: [&mut [f64; 8]; 2]) {
    let [o0, o1] = out;
    mat_vec_8(m, v[0], o0);
    mat_vec_8(m, v[1], o1);
}

/// `out = m·v` for a column-major 8 × 8 `m`, each element summed over j in order.
#[inline(always)]
fn mat_vec_8(m: &[f64; 64], v: &[f64; 8], out: &mut [f64; 8]) {
    let mut acc = [0.0; 8];
    for (j, col) in m.chunks_exact(8).enumerate() {
        for i in 0..8 {
            acc[i] += col[i] * v[j];
        }
    }
    *out = acc;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ladder(cond: TipCondition, n: usize) -> DriftLadder {
        let t = ModeTable::build(cond, n, 0.1, 0.6, ModeTable::DEFAULT_SPACING).unwrap();
        DriftLadder::build(&t, n).unwrap()
    }

    /// A state on the three lowest modes.
    fn low_mode_state(n: usize) -> ModalState {
        let mut s = ModalState::zeros(n);
        s.q[..3].copy_from_slice(&[1.0, -0.4, 0.1]);
        s.qd[..3].copy_from_slice(&[-20.0, 35.0, 5.0]);
        s
    }

    /// Largest difference on the three lowest modes between climbing `from → to` node by node
    /// and one direct projection, and after climbing back.
    fn climb_errors(l: &DriftLadder, from: usize, to: usize) -> (f64, f64) {
        let n = l.modes();
        let s0 = low_mode_state(n);
        let (mut s, mut scratch) = (s0.clone(), ModalState::zeros(n));
        l.climb(from, to, &mut s, &mut scratch);
        let mut o = vec![0.0; n * n];
        overlap_matrix(
            BasisRef::table(l.basis(from)),
            BasisRef::table(l.basis(to)),
            &mut o,
        );
        let mut direct = 0.0f64;
        for i in 0..3 {
            let d: f64 = (0..n).map(|j| o[i * n + j] * s0.q[j]).sum();
            direct = direct.max((s.q[i] - d).abs());
        }
        l.climb(to, from, &mut s, &mut scratch);
        let back = (0..3).map(|i| (s.q[i] - s0.q[i]).abs()).fold(0.0, f64::max);
        (direct, back)
    }

    /// Climbing node by node and one direct projection across the same span are both exact
    /// overlaps; they differ by what the truncated basis loses on the way, which shrinks as
    /// modes are added (a wrong overlap, or one applied the wrong way, would not). Climbing back
    /// returns to the start up to the O(Δε) the projection drops at the contact (the old
    /// displacement is continued straight below its ε) — with any number of modes.
    #[test]
    fn climbing_converges_to_the_direct_projection_with_more_modes() {
        for cond in [TipCondition::Pinned, TipCondition::Clamped] {
            let (l8, l16) = (ladder(cond, 8), ladder(cond, 16));
            let (d8, b8) = climb_errors(&l8, 40, 52);
            let (d16, b16) = climb_errors(&l16, 40, 52);
            assert!(l8.eps(52) - l8.eps(40) > 0.03);
            assert!(d8 < 1e-2 && d16 < 0.5 * d8, "{cond:?}: {d8:e} → {d16:e}");
            assert!(b8 < 1e-2 && b16 < 1e-2, "{cond:?}: {b8:e}, {b16:e}");
        }
    }

    #[test]
    fn nearest_node_brackets_eps() {
        let l = ladder(TipCondition::Pinned, 8);
        for eps in [0.1, 0.2345, 0.4, 0.6] {
            let k = l.nearest(eps);
            let lo = if k > 0 { l.eps(k - 1) } else { 0.0 };
            let hi = if k + 1 < l.bases.len() {
                l.eps(k + 1)
            } else {
                1.0
            };
            assert!(lo < eps + 1e-12 && eps < hi + 1e-12, "{eps}: node {k}");
        }
        // Walking from any node finds the same node, away from the halfway points.
        for eps in (0..=200).map(|i| 0.05 + 0.6 * i as f64 / 200.0) {
            let k = l.nearest(eps);
            let b = &l.bounds;
            if b.iter().any(|&m| (m - eps).abs() < 1e-12) {
                continue;
            }
            for from in [0, k.saturating_sub(3), k, k + 2, l.nodes() - 1] {
                assert_eq!(l.nearest_from(from, eps), k, "{eps} from {from}");
            }
        }
        // Projections at a node are those of its basis.
        let mut p = ShapeProjections::with_capacity(8);
        p.compute(BasisRef::table(l.basis(20)));
        assert_eq!(p.rotation, l.projections(20).rotation);
    }

    #[test]
    fn the_avx_climb_gives_the_same_bits() {
        if !cpu_has_avx() {
            return;
        }
        // Values of mixed signs and magnitudes, whose sums round differently in other orders.
        let x =
            |k: usize| ((k as f64 * 0.618_033_988_75).fract() - 0.5) * 10f64.powi(k as i32 % 7 - 3);
        let m: [f64; 64] = std::array::from_fn(x);
        let v: [f64; 8] = std::array::from_fn(|k| x(k + 64));
        let w: [f64; 8] = std::array::from_fn(|k| x(k + 72));
        let (mut a, mut b, mut c, mut d) = ([0.0; 8], [0.0; 8], [0.0; 8], [0.0; 8]);
        mat_vec_8_pair(true, &m, [&v, &w], [&mut a, &mut b]);
        mat_vec_8_pair(false, &m, [&v, &w], [&mut c, &mut d]);
        assert_eq!(a.map(f64::to_bits), c.map(f64::to_bits));
        assert_eq!(b.map(f64::to_bits), d.map(f64::to_bits));
        assert_ne!(a, [0.0; 8]);
    }
}
