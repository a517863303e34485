//! Obstacles in the whisking plane and contact detection.
//!
//! Obstacles are axis-aligned rectangles and convex polygons (stored as counter-clockwise
//! polygons), circles (vertical poles) and half-plane walls, each with its own friction
//! coefficient, an optional constant velocity and an optional height range (2.5-D: a whisker
//! sees only obstacles whose range contains its plane height). World coordinates in meters.
//!
//! Detection works on the whisker's rest shape at its current pose (a free whisker has no other
//! shape): a polyline of the rest parabola. Each check also yields a safe time until the next
//! possible contact (distance over the largest speed of any whisker point), so free whiskers
//! far from obstacles cost almost nothing; when a check finds penetration, the instant of
//! first contact is located by bisection between the last clear time and now (so event times
//! do not depend on the step), and the touching features are identified just before it.

use crate::model::statics::shooting::rest_parabola;

/// 2-vector helpers.
pub type V2 = [f64; 2];

#[inline]
fn sub(a: V2, b: V2) -> V2 {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
pub(crate) fn add(a: V2, b: V2) -> V2 {
    [a[0] + b[0], a[1] + b[1]]
}
#[inline]
fn scale(a: V2, k: f64) -> V2 {
    [a[0] * k, a[1] * k]
}
#[inline]
fn dot(a: V2, b: V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
#[inline]
fn cross(a: V2, b: V2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
#[inline]
fn norm(a: V2) -> f64 {
    a[0].hypot(a[1])
}

/// Shape of an obstacle (world frame at t = 0, meters).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Convex polygon, vertices counter-clockwise.
    Polygon {
        /// Vertices.
        vertices: Vec<V2>,
    },
    /// Circle (a vertical pole).
    Circle {
        /// Center.
        center: V2,
        /// Radius.
        radius: f64,
    },
    /// Half-plane: solid where `(p − point)·normal < 0`.
    Wall {
        /// A point on the boundary.
        point: V2,
        /// Unit outward normal.
        normal: V2,
    },
}

/// An obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Geometry at t = 0.
    pub shape: Shape,
    /// Friction coefficient μ.
    pub friction: f64,
    /// Constant velocity [m/s].
    pub velocity: V2,
    /// Height range [m] (2.5-D); `None` = every plane.
    pub height_range: Option<[f64; 2]>,
}

/// A geometry error (degenerate or non-convex polygons, bad circles).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ShapeError(pub String);

impl Obstacle {
    /// An axis-aligned rectangle.
    pub fn rectangle(min: V2, max: V2, friction: f64) -> Result<Self, ShapeError> {
        if !(min[0] < max[0] && min[1] < max[1]) {
            return Err(ShapeError(format!(
                "rectangle min {min:?} must be below and left of max {max:?}"
            )));
        }
        Self::polygon(vec![min, [max[0], min[1]], max, [min[0], max[1]]], friction)
    }

    /// A convex polygon; vertices may be given in either orientation.
    pub fn polygon(mut vertices: Vec<V2>, friction: f64) -> Result<Self, ShapeError> {
        let n = vertices.len();
        if n < 3 {
            return Err(ShapeError(format!(
                "a polygon needs at least 3 vertices, got {n}"
            )));
        }
        let area: f64 = (0..n)
            .map(|i| cross(vertices[i], vertices[(i + 1) % n]))
            .sum::<f64>()
            * 0.5;
        if area.abs() < 1e-18 {
            return Err(ShapeError("polygon has zero area".into()));
        }
        if area < 0.0 {
            vertices.reverse();
        }
        for i in 0..n {
            let (a, b, c) = (vertices[i], vertices[(i + 1) % n], vertices[(i + 2) % n]);
            if cross(sub(b, a), sub(c, b)) <= 0.0 {
                return Err(ShapeError(format!(
                    "polygon is not strictly convex at vertex {}",
                    (i + 1) % n
                )));
            }
        }
        Ok(Self {
            shape: Shape::Polygon { vertices },
            friction,
            velocity: [0.0, 0.0],
            height_range: None,
        })
    }

    /// A circle.
    pub fn circle(center: V2, radius: f64, friction: f64) -> Result<Self, ShapeError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(ShapeError(format!("circle radius {radius} must be > 0")));
        }
        Ok(Self {
            shape: Shape::Circle { center, radius },
            friction,
            velocity: [0.0, 0.0],
            height_range: None,
        })
    }

    /// A half-plane wall with outward normal `normal` (normalized here).
    pub fn wall(point: V2, normal: V2, friction: f64) -> Result<Self, ShapeError> {
        let l = norm(normal);
        if !(l.is_finite() && l > 0.0) {
            return Err(ShapeError(format!(
                "wall normal {normal:?} must be non-zero"
            )));
        }
        Ok(Self {
            shape: Shape::Wall {
                point,
                normal: scale(normal, 1.0 / l),
            },
            friction,
            velocity: [0.0, 0.0],
            height_range: None,
        })
    }

    /// The mirror image across the x axis (y → −y), for whiskers simulated in the mirrored
    /// frame (left-side whiskers); polygons stay counter-clockwise.
    pub fn mirrored(&self) -> Self {
        let m = |p: V2| [p[0], -p[1]];
        let shape = match &self.shape {
            Shape::Polygon { vertices } => Shape::Polygon {
                vertices: vertices.iter().rev().map(|v| m(*v)).collect(),
            },
            Shape::Circle { center, radius } => Shape::Circle {
                center: m(*center),
                radius: *radius,
            },
            Shape::Wall { point, normal } => Shape::Wall {
                point: m(*point),
                normal: m(*normal),
            },
        };
        Self {
            shape,
            friction: self.friction,
            velocity: m(self.velocity),
            height_range: self.height_range,
        }
    }

    /// Whether a whisker in the plane at `height` [m] sees this obstacle.
    pub fn visible_at(&self, height: f64) -> bool {
        self.height_range
            .is_none_or(|[lo, hi]| (lo..=hi).contains(&height))
    }

    /// Offset of the obstacle at time t.
    #[inline]
    pub fn offset(&self, t: f64) -> V2 {
        scale(self.velocity, t)
    }

    /// Vertex i at time t.
    pub fn vertex(&self, i: usize, t: f64) -> V2 {
        match &self.shape {
            Shape::Polygon { vertices } => add(vertices[i % vertices.len()], self.offset(t)),
            _ => panic!("only polygons have vertices"),
        }
    }

    /// Face i at time t: (start, unit direction, unit outward normal, length); walls have one
    /// face of infinite length.
    pub fn face(&self, i: usize, t: f64) -> (V2, V2, V2, f64) {
        match &self.shape {
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let a = add(vertices[i % n], self.offset(t));
                let b = add(vertices[(i + 1) % n], self.offset(t));
                let e = sub(b, a);
                let l = norm(e);
                let d = scale(e, 1.0 / l);
                (a, d, [d[1], -d[0]], l)
            }
            Shape::Wall { point, normal } => (
                add(*point, self.offset(t)),
                [-normal[1], normal[0]],
                *normal,
                f64::INFINITY,
            ),
            Shape::Circle { .. } => panic!("circles have no faces"),
        }
    }

    /// Number of vertices (faces) of a polygon; 1 face for a wall.
    pub fn faces(&self) -> usize {
        match &self.shape {
            Shape::Polygon { vertices } => vertices.len(),
            Shape::Wall { .. } => 1,
            Shape::Circle { .. } => 0,
        }
    }

    /// Signed distance of a point to the obstacle at time t (negative inside).
    pub fn signed_distance(&self, p: V2, t: f64) -> f64 {
        let q = sub(p, self.offset(t));
        match &self.shape {
            Shape::Circle { center, radius } => norm(sub(q, *center)) - radius,
            Shape::Wall { point, normal } => wall_gap(q, *point, *normal),
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let mut inside = true;
                let mut best = f64::INFINITY;
                let mut max_plane = f64::NEG_INFINITY;
                for i in 0..n {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    let e = sub(b, a);
                    let l = norm(e);
                    let outward = [e[1] / l, -e[0] / l];
                    let plane = dot(sub(q, a), outward);
                    max_plane = max_plane.max(plane);
                    if plane > 0.0 {
                        inside = false;
                    }
                    let u = (dot(sub(q, a), e) / (l * l)).clamp(0.0, 1.0);
                    best = best.min(norm(sub(q, add(a, scale(e, u)))));
                }
                if inside {
                    max_plane
                } else {
                    best
                }
            }
        }
    }

    /// A point strictly inside (for deciding which side of a whisker the obstacle is on).
    pub fn interior_point(&self, t: f64) -> V2 {
        let o = self.offset(t);
        match &self.shape {
            Shape::Polygon { vertices } => {
                let n = vertices.len() as f64;
                let c = vertices.iter().fold([0.0, 0.0], |acc, v| add(acc, *v));
                add(scale(c, 1.0 / n), o)
            }
            Shape::Circle { center, .. } => add(*center, o),
            Shape::Wall { point, normal } => add(sub(*point, *normal), o),
        }
    }

    /// Largest distance from the shape's reference point: a bound for reach tests
    /// (infinite for walls).
    fn extent(&self) -> (V2, f64) {
        match &self.shape {
            Shape::Polygon { vertices } => {
                let c = self.interior_point(0.0);
                (
                    c,
                    vertices
                        .iter()
                        .map(|v| norm(sub(*v, c)))
                        .fold(0.0, f64::max),
                )
            }
            Shape::Circle { center, radius } => (*center, *radius),
            Shape::Wall { point, .. } => (*point, f64::INFINITY),
        }
    }

    /// A lower bound of the distance between the obstacle at time t and any point within
    /// `radius` of `center` (−∞ for walls, which need an exact test).
    pub fn coarse_distance(&self, center: V2, radius: f64, t: f64) -> f64 {
        let (c, r) = self.extent();
        if !r.is_finite() {
            return f64::NEG_INFINITY;
        }
        norm(sub(add(c, self.offset(t)), center)) - r - radius
    }

    /// Whether the polyline `points` (world, meters) enters the obstacle at time t.
    pub fn intersects_polyline(&self, points: &[V2], t: f64) -> bool {
        if points.iter().any(|p| self.signed_distance(*p, t) < 0.0) {
            return true;
        }
        match &self.shape {
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                points.windows(2).any(|w| {
                    (0..n).any(|i| {
                        segments_cross(w[0], w[1], self.vertex(i, t), self.vertex(i + 1, t))
                    })
                })
            }
            Shape::Circle { center, radius } => {
                let c = add(*center, self.offset(t));
                points
                    .windows(2)
                    .any(|w| segment_distance(w[0], w[1], c, c).0 < *radius)
            }
            Shape::Wall { .. } => false,
        }
    }

    /// True if the obstacle cannot reach within `radius` of `center` at any time in `[t0, t1]`.
    pub fn out_of_reach(&self, center: V2, radius: f64, t0: f64, t1: f64) -> bool {
        let (c, r) = self.extent();
        if !r.is_finite() {
            return false;
        }
        let speed = norm(self.velocity);
        let c0 = add(c, self.offset(t0));
        norm(sub(c0, center)) - r - radius - speed * (t1 - t0).max(0.0) > 0.0
    }
}

/// The rest shape of a whisker sampled as a polyline, in its own frame (meters): x along the
/// base tangent, y toward protraction.
#[derive(Debug, Clone, PartialEq)]
pub struct RestPolyline {
    /// Arc length from the base [m] of each vertex.
    pub arc: Vec<f64>,
    /// Vertices in the whisker frame [m].
    pub points: Vec<V2>,
    /// Unit tangents there.
    pub tangents: Vec<V2>,
}

impl RestPolyline {
    /// `segments` equal arc-length pieces of the parabola y = A·x² (A in 1/m) of arc length
    /// `length` [m]; a straight whisker needs one segment.
    pub fn new(curvature_per_m: f64, length: f64, segments: usize) -> Self {
        let n = if curvature_per_m == 0.0 {
            1
        } else {
            segments.max(2)
        };
        let (mut arc, mut points, mut tangents) = (
            Vec::with_capacity(n + 1),
            Vec::with_capacity(n + 1),
            Vec::with_capacity(n + 1),
        );
        for k in 0..=n {
            let s = length * k as f64 / n as f64;
            let (phi, p) = rest_parabola(curvature_per_m, s);
            arc.push(s);
            points.push(p);
            tangents.push([phi.cos(), phi.sin()]);
        }
        Self {
            arc,
            points,
            tangents,
        }
    }

    /// The polyline placed at base `base` with base angle `angle`.
    pub fn placed(&self, base: V2, angle: f64, out: &mut Vec<V2>) {
        let (s, c) = angle.sin_cos();
        out.clear();
        out.extend(self.points.iter().map(|p| placed_point(*p, base, (s, c))));
    }

    /// [`Probe::distance`] of `obstacle` from this shape placed at `base`, `angle`, if it is a
    /// wall: the operations of [`Self::placed`] and then the probe's, point by point, without
    /// writing the placed points (a free whisker near a wall is checked every step or so).
    pub fn wall_distance(&self, base: V2, angle: f64, obstacle: &Obstacle, t: f64) -> Option<f64> {
        let Shape::Wall { point, normal } = &obstacle.shape else {
            return None;
        };
        let (s, c) = angle.sin_cos();
        let off = obstacle.offset(t);
        #[cfg(target_arch = "x86_64")]
        if crate::model::dynamics::cpu_has_avx() {
            // SAFETY: the CPU runs AVX.
            return Some(unsafe {
                wall_distance_avx(&self.points, base, (s, c), off, *point, *normal)
            });
        }
        Some(wall_distance_of(
            &self.points,
            base,
            (s, c),
            off,
            *point,
            *normal,
        ))
    }
}

/// `p` (whisker frame) placed at `base`, turned by the angle of sine and cosine `(s, c)`.
#[inline(always)]
fn placed_point(p: V2, base: V2, (s, c): (f64, f64)) -> V2 {
    [base[0] + c * p[0] - s * p[1], base[1] + s * p[0] + c * p[1]]
}

/// The least [`wall_gap`] of `points` placed at `base` turned by the angle of sine and cosine
/// `sc` ([`placed_point`], as [`RestPolyline::placed`] does), `off` the wall's displacement.
#[inline]
fn wall_distance_of(points: &[V2], base: V2, sc: (f64, f64), off: V2, point: V2, n: V2) -> f64 {
    points
        .iter()
        .map(|p| wall_gap(sub(placed_point(*p, base, sc), off), point, n))
        .fold(f64::INFINITY, f64::min)
}

/// [`wall_distance_of`] four points at a time: each point's gap by the same operations in the
/// same order as [`placed_point`] and [`wall_gap`] (no fused multiply-add), so the same value;
/// the least of them is the same whatever the order it is taken in (the gaps are finite, and a
/// zero's sign counts nowhere).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn wall_distance_avx(
    points: &[V2],
    base: V2,
    (s, c): (f64, f64),
    off: V2,
    point: V2,
    n: V2,
) -> f64 {
    use std::arch::x86_64::*;
    let quads = points.len() / 4;
    let splat = |x: f64| _mm256_set1_pd(x);
    let (b0, b1, vs, vc) = (splat(base[0]), splat(base[1]), splat(s), splat(c));
    let (o0, o1, p0, p1, n0, n1) = (
        splat(off[0]),
        splat(off[1]),
        splat(point[0]),
        splat(point[1]),
        splat(n[0]),
        splat(n[1]),
    );
    let mut least = splat(f64::INFINITY);
    for q in 0..quads {
        // SAFETY: points 4q .. 4q + 3 exist; a V2 is two f64 side by side.
        let at = points.as_ptr().add(4 * q).cast::<f64>();
        let (a, b) = (_mm256_loadu_pd(at), _mm256_loadu_pd(at.add(4)));
        // x and y of the four points (in the order 0, 2, 1, 3).
        let (x, y) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
        let wx = _mm256_sub_pd(
            _mm256_add_pd(b0, _mm256_mul_pd(vc, x)),
            _mm256_mul_pd(vs, y),
        );
        let wy = _mm256_add_pd(
            _mm256_add_pd(b1, _mm256_mul_pd(vs, x)),
            _mm256_mul_pd(vc, y),
        );
        let dx = _mm256_sub_pd(_mm256_sub_pd(wx, o0), p0);
        let dy = _mm256_sub_pd(_mm256_sub_pd(wy, o1), p1);
        let gap = _mm256_add_pd(_mm256_mul_pd(dx, n0), _mm256_mul_pd(dy, n1));
        least = _mm256_min_pd(least, gap);
    }
    let mut lanes = [0.0; 4];
    _mm256_storeu_pd(lanes.as_mut_ptr(), least);
    let rest = wall_distance_of(&points[4 * quads..], base, (s, c), off, point, n);
    lanes.iter().fold(rest, |m, &g| m.min(g))
}

/// Signed distance of `q` (in the wall's own frame, its motion taken out) to the wall through
/// `point` with outward unit `normal`: negative inside.
#[inline]
fn wall_gap(q: V2, point: V2, normal: V2) -> f64 {
    dot(sub(q, point), normal)
}

/// Squared distance from point `p` to the segment `a`–`b`.
#[inline]
pub fn point_segment_dist2(p: V2, a: V2, b: V2) -> f64 {
    let d = sub(b, a);
    let r = sub(p, a);
    let dd = dot(d, d);
    let u = if dd > 0.0 {
        (dot(r, d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = sub(r, scale(d, u));
    dot(q, q)
}

/// Closest points of segments [a0, a1] and [b0, b1]: (distance, u on a, v on b).
pub fn segment_distance(a0: V2, a1: V2, b0: V2, b1: V2) -> (f64, f64, f64) {
    let (d1, d2, r) = (sub(a1, a0), sub(b1, b0), sub(a0, b0));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let (mut u, mut v);
    if a <= 1e-300 && e <= 1e-300 {
        return (norm(r), 0.0, 0.0);
    }
    if a <= 1e-300 {
        u = 0.0;
        v = (f / e).clamp(0.0, 1.0);
    } else {
        let c = dot(d1, r);
        if e <= 1e-300 {
            v = 0.0;
            u = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            u = if denom > 1e-300 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            v = (b * u + f) / e;
            if v < 0.0 {
                v = 0.0;
                u = (-c / a).clamp(0.0, 1.0);
            } else if v > 1.0 {
                v = 1.0;
                u = ((b - c) / a).clamp(0.0, 1.0);
            }
        }
    }
    let pa = add(a0, scale(d1, u));
    let pb = add(b0, scale(d2, v));
    (norm(sub(pa, pb)), u, v)
}

/// Which feature of an obstacle the whisker touches first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Touch {
    /// An interior point of the whisker on a polygon vertex.
    Vertex {
        /// Vertex index.
        vertex: usize,
        /// Arc length of the touching point [m].
        arc: f64,
    },
    /// An interior point of the whisker tangent to a face (curved whiskers) or wall.
    Face {
        /// Face index.
        face: usize,
        /// Arc length [m].
        arc: f64,
    },
    /// The whisker's tip on a face or wall.
    TipOnFace {
        /// Face index.
        face: usize,
    },
    /// An interior point tangent to a circle.
    Circle {
        /// Arc length [m].
        arc: f64,
    },
    /// The tip on a circle.
    TipOnCircle,
    /// Already penetrating (a released whisker landing on the obstacle): the feature is found
    /// by the caller.
    Landing,
}

/// Geometry of one whisker–obstacle check.
pub struct Probe<'a> {
    /// The obstacle.
    pub obstacle: &'a Obstacle,
    /// Polyline vertices in the world at the instant.
    pub world: &'a [V2],
    /// The rest polyline (arc lengths, frame tangents).
    pub rest: &'a RestPolyline,
    /// Time.
    pub t: f64,
}

impl Probe<'_> {
    /// Whether the whisker penetrates the obstacle.
    pub fn penetrates(&self) -> bool {
        let o = self.obstacle;
        match &o.shape {
            Shape::Wall { .. } | Shape::Circle { .. } => self.distance() < 0.0,
            Shape::Polygon { vertices } => {
                // Any whisker vertex inside, or any whisker segment crossing an edge.
                if self
                    .world
                    .iter()
                    .any(|p| o.signed_distance(*p, self.t) < 0.0)
                {
                    return true;
                }
                let n = vertices.len();
                for w in self.world.windows(2) {
                    for i in 0..n {
                        let (a, b) = (o.vertex(i, self.t), o.vertex(i + 1, self.t));
                        if segments_cross(w[0], w[1], a, b) {
                            return true;
                        }
                    }
                }
                false
            }
        }
    }

    /// Distance between the whisker and the obstacle: negative exactly when it penetrates
    /// ([`Self::penetrates`]), then a penetration depth estimate.
    pub fn distance(&self) -> f64 {
        let o = self.obstacle;
        match &o.shape {
            // `signed_distance` point by point, with the wall's offset computed once.
            Shape::Wall { point, normal } => {
                let off = o.offset(self.t);
                self.world
                    .iter()
                    .map(|p| wall_gap(sub(*p, off), *point, *normal))
                    .fold(f64::INFINITY, f64::min)
            }
            Shape::Circle { center, radius } => {
                let c = add(*center, o.offset(self.t));
                self.world
                    .windows(2)
                    .map(|w| point_segment_dist2(c, w[0], w[1]))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt()
                    - radius
            }
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let mut best = f64::INFINITY;
                for w in self.world.windows(2) {
                    for i in 0..n {
                        let (a, b) = (o.vertex(i, self.t), o.vertex(i + 1, self.t));
                        best = best.min(segment_distance(w[0], w[1], a, b).0);
                    }
                }
                if self.penetrates() {
                    -best.max(1e-300)
                } else {
                    best
                }
            }
        }
    }

    /// The feature touched, from the closest pair (call just before penetration).
    pub fn touch(&self) -> Touch {
        let o = self.obstacle;
        let tip_arc = *self.rest.arc.last().expect("a polyline");
        let seg_arc =
            |k: usize, u: f64| self.rest.arc[k] + u * (self.rest.arc[k + 1] - self.rest.arc[k]);
        let near_tip = |arc: f64| tip_arc - arc <= 1e-9 * tip_arc.max(1e-3);
        match &o.shape {
            Shape::Circle { center, .. } => {
                let c = add(*center, o.offset(self.t));
                let (mut best, mut arc) = (f64::INFINITY, 0.0);
                for (k, w) in self.world.windows(2).enumerate() {
                    let (d, u, _) = segment_distance(w[0], w[1], c, c);
                    if d < best {
                        best = d;
                        arc = seg_arc(k, u);
                    }
                }
                if near_tip(arc) {
                    Touch::TipOnCircle
                } else {
                    Touch::Circle { arc }
                }
            }
            Shape::Wall { .. } => {
                let (k, _) = self
                    .world
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (k, o.signed_distance(*p, self.t)))
                    .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                if k + 1 == self.world.len() {
                    Touch::TipOnFace { face: 0 }
                } else {
                    Touch::Face {
                        face: 0,
                        arc: self.rest.arc[k],
                    }
                }
            }
            Shape::Polygon { vertices } => {
                let n = vertices.len();
                let (mut best, mut pick) = (f64::INFINITY, (0usize, 0usize, 0.0f64, 0.0f64));
                for (k, w) in self.world.windows(2).enumerate() {
                    for i in 0..n {
                        let (a, b) = (o.vertex(i, self.t), o.vertex(i + 1, self.t));
                        let (d, u, v) = segment_distance(w[0], w[1], a, b);
                        if d < best - 1e-15 {
                            best = d;
                            pick = (k, i, u, v);
                        }
                    }
                }
                let (k, i, u, v) = pick;
                let arc = seg_arc(k, u);
                let edge_len = norm(sub(o.vertex(i + 1, self.t), o.vertex(i, self.t)));
                let at_vertex = v <= 1e-9
                    || v >= 1.0 - 1e-9
                    || (v * edge_len) < 1e-12
                    || ((1.0 - v) * edge_len) < 1e-12;
                if near_tip(arc) {
                    // The tip: on a face, or on a corner (then the face it is approaching).
                    let face = if at_vertex {
                        let vi = if v < 0.5 { i } else { (i + 1) % n };
                        self.tip_face_at_corner(vi)
                    } else {
                        i
                    };
                    Touch::TipOnFace { face }
                } else if at_vertex {
                    Touch::Vertex {
                        vertex: if v < 0.5 { i } else { (i + 1) % n },
                        arc,
                    }
                } else {
                    Touch::Face { face: i, arc }
                }
            }
        }
    }

    /// Of the two faces meeting at corner `vi`, the one the tip's motion points into.
    fn tip_face_at_corner(&self, vi: usize) -> usize {
        let n = self.obstacle.faces();
        let prev = (vi + n - 1) % n;
        let w = self.world;
        let tip_dir = sub(w[w.len() - 1], w[w.len() - 2]);
        let (_, _, n_prev, _) = self.obstacle.face(prev, self.t);
        let (_, _, n_next, _) = self.obstacle.face(vi, self.t);
        // The face whose outward normal opposes the tip direction most.
        if dot(tip_dir, n_prev) < dot(tip_dir, n_next) {
            prev
        } else {
            vi
        }
    }
}

/// Proper or touching intersection of two segments.
fn segments_cross(p0: V2, p1: V2, q0: V2, q1: V2) -> bool {
    let d1 = cross(sub(q1, q0), sub(p0, q0));
    let d2 = cross(sub(q1, q0), sub(p1, q0));
    let d3 = cross(sub(p1, p0), sub(q0, p0));
    let d4 = cross(sub(p1, p0), sub(q1, p0));
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall's distance without placing the shape is the probe's on the placed shape, to the
    /// bit (moving walls, both sides, a curved shape); other obstacles are left to the probe.
    #[test]
    fn a_walls_distance_needs_no_placed_shape() {
        let rest = RestPolyline::new(30.0, 0.03, 96);
        let mut world = Vec::new();
        let mut wall = Obstacle::wall([0.004, 0.012], [-0.6, -0.8], 0.3).unwrap();
        wall.velocity = [1e-3, -2e-3];
        for (k, angle) in [-1.2, -0.3, 0.0, 0.41, 1.3].into_iter().enumerate() {
            let (base, t) = ([1e-3 * k as f64, -2e-3], 0.1 * k as f64);
            rest.placed(base, angle, &mut world);
            let probe = Probe {
                obstacle: &wall,
                world: &world,
                rest: &rest,
                t,
            };
            let fused = rest.wall_distance(base, angle, &wall, t).unwrap();
            assert_eq!(fused.to_bits(), probe.distance().to_bits(), "angle {angle}");
        }
        let pole = Obstacle::circle([0.0, 0.02], 5e-4, 0.3).unwrap();
        assert_eq!(rest.wall_distance([0.0, 0.0], 0.0, &pole, 0.0), None);
    }

    /// The four-at-a-time wall distance is the point-by-point one to the bit, for every count
    /// of points (whole quads and the rest), angles and walls either side.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_points_at_a_time_give_the_same_bits() {
        if !crate::model::dynamics::cpu_has_avx() {
            return;
        }
        for segments in [2, 3, 4, 6, 7, 96] {
            let rest = RestPolyline::new(41.0, 0.027, segments);
            for angle in [-2.1, -0.7, 0.0, 0.2, 1.1, 3.0] {
                let sc = f64::sin_cos(angle);
                for (point, n) in [([0.01, 0.0], [-1.0, 0.0]), ([0.0, -0.02], [0.6, 0.8])] {
                    let (base, off) = ([1.3e-3, -4e-4], [2e-5, -7e-6]);
                    let one = wall_distance_of(&rest.points, base, sc, off, point, n);
                    // SAFETY: the CPU runs AVX.
                    let four = unsafe { wall_distance_avx(&rest.points, base, sc, off, point, n) };
                    assert_eq!(
                        one.to_bits(),
                        four.to_bits(),
                        "{segments} segments, {angle} rad"
                    );
                }
            }
        }
    }

    #[test]
    fn polygon_orientation_and_convexity() {
        let p =
            Obstacle::polygon(vec![[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]], 0.3).unwrap();
        let Shape::Polygon { vertices } = &p.shape else {
            unreachable!()
        };
        let area: f64 = (0..4)
            .map(|i| cross(vertices[i], vertices[(i + 1) % 4]))
            .sum();
        assert!(area > 0.0, "reordered counter-clockwise");
        assert!(
            Obstacle::polygon(vec![[0.0, 0.0], [1.0, 0.0], [0.2, 0.2], [0.0, 1.0]], 0.0).is_err()
        );
        assert!(Obstacle::rectangle([1.0, 0.0], [0.0, 1.0], 0.0).is_err());
        // Face 0 of a CCW square runs along +x with outward normal −y.
        let r = Obstacle::rectangle([0.0, 0.0], [1.0, 1.0], 0.0).unwrap();
        let (_, d, n, l) = r.face(0, 0.0);
        assert_eq!((d, n, l), ([1.0, 0.0], [0.0, -1.0], 1.0));
        assert!((r.signed_distance([0.5, 0.25], 0.0) + 0.25).abs() < 1e-15);
        assert!((r.signed_distance([2.0, 0.5], 0.0) - 1.0).abs() < 1e-15);
    }

    /// The contact search reads penetration off the sign of `distance`: the two must agree for
    /// every shape, clear, grazing and penetrating.
    #[test]
    fn distance_is_negative_exactly_when_penetrating() {
        let rest = RestPolyline::new(30.0, 0.03, 96);
        let obstacles = [
            Obstacle::wall([0.0, 0.02], [0.0, -1.0], 0.3).unwrap(),
            Obstacle::circle([0.004, 0.02], 0.001, 0.3).unwrap(),
            Obstacle::rectangle([-0.002, 0.015], [0.006, 0.03], 0.3).unwrap(),
            Obstacle::polygon(vec![[0.0, 0.025], [0.01, 0.02], [0.01, 0.03]], 0.3).unwrap(),
        ];
        let mut w = Vec::new();
        let (mut seen_in, mut seen_out) = (0, 0);
        for o in &obstacles {
            for k in 0..400 {
                let angle = 0.2 + 1.4 * k as f64 / 400.0;
                rest.placed([0.0, 0.0], angle, &mut w);
                let p = Probe {
                    obstacle: o,
                    world: &w,
                    rest: &rest,
                    t: 0.0,
                };
                let pen = p.penetrates();
                assert_eq!(p.distance() < 0.0, pen, "{o:?} at {angle} rad");
                if pen {
                    seen_in += 1;
                } else {
                    seen_out += 1;
                }
            }
        }
        assert!(
            seen_in > 100 && seen_out > 100,
            "{seen_in} in, {seen_out} out"
        );
    }

    #[test]
    fn identifies_touching_features() {
        let rest = RestPolyline::new(0.0, 1.0, 1);
        let mut w = Vec::new();
        // A straight whisker tilted slightly down, below the corner (0.5, 0.01) of a box.
        let boxed = Obstacle::rectangle([0.5, 0.01], [0.8, 0.5], 0.0).unwrap();
        rest.placed([0.0, 0.0], -0.01, &mut w);
        let p = Probe {
            obstacle: &boxed,
            world: &w,
            rest: &rest,
            t: 0.0,
        };
        assert!(!p.penetrates());
        match p.touch() {
            Touch::Vertex { vertex: 0, arc } => assert!((arc - 0.5).abs() < 1e-3),
            other => panic!("{other:?}"),
        }
        // Tip against a wall.
        rest.placed([0.0, 0.0], 0.0, &mut w);
        let wall = Obstacle::wall([1.2, 0.0], [-1.0, 0.0], 0.0).unwrap();
        let p = Probe {
            obstacle: &wall,
            world: &w,
            rest: &rest,
            t: 0.0,
        };
        assert!(matches!(p.touch(), Touch::TipOnFace { face: 0 }));
        assert!((p.distance() - 0.2).abs() < 1e-15);
        // Tip on the face of a box ahead, and penetration once it moves in.
        let ahead = Obstacle::rectangle([0.9, -0.5], [1.5, 0.5], 0.0).unwrap();
        let p = Probe {
            obstacle: &ahead,
            world: &w,
            rest: &rest,
            t: 0.0,
        };
        assert!(p.penetrates());
        rest.placed([-0.2, 0.0], 0.0, &mut w);
        let p = Probe {
            obstacle: &ahead,
            world: &w,
            rest: &rest,
            t: 0.0,
        };
        assert!(!p.penetrates());
        assert!(
            matches!(p.touch(), Touch::TipOnFace { face: 3 }),
            "{:?}",
            p.touch()
        );
    }

    #[test]
    fn moving_obstacles_and_reach() {
        let mut c = Obstacle::circle([1.0, 0.0], 0.1, 0.0).unwrap();
        c.velocity = [-1.0, 0.0];
        assert!((c.signed_distance([0.0, 0.0], 0.5) - 0.4).abs() < 1e-15);
        assert!(c.out_of_reach([0.0, 0.0], 0.5, 0.0, 0.1));
        assert!(!c.out_of_reach([0.0, 0.0], 0.5, 0.0, 0.5));
    }
}
