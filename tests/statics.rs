//! The quasi-static contact statics against the small-angle closed forms (eqs 30, 43) at tiny
//! deflection, and two independent large-deflection solvers (shooting with an adaptive
//! integrator; Chebyshev collocation) against each other.

use whisker_emu::model::statics::collocation::solve_collocation;
use whisker_emu::model::statics::shooting::rest_parabola;
use whisker_emu::model::statics::small_angle;
use whisker_emu::model::statics::{
    solve, solve_reference, solve_runtime, Clamp, ContactSpec, Friction, Integrator, Motion,
    Solution, Surface, Unknowns, WhiskerPoint,
};

const SIGMA_TIP: f64 = 0.95;

fn clamp(curvature: f64) -> Clamp {
    Clamp {
        base: [0.0, 0.0],
        angle: 0.0,
        curvature,
        sigma_tip: SIGMA_TIP,
    }
}

fn spec(
    surface: Surface,
    at: WhiskerPoint,
    mu: f64,
    dir: f64,
    side: f64,
    orient: f64,
) -> ContactSpec {
    ContactSpec {
        surface,
        at,
        mu,
        friction: Friction::Slide { dir },
        side,
        orient,
    }
}

/// Rest-shape point and unit normal (protraction side) at arc length σ.
fn rest(a: f64, sigma: f64) -> ([f64; 2], [f64; 2]) {
    let (phi, p) = rest_parabola(a, sigma);
    (p, [-phi.sin(), phi.cos()])
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn tiny_deflection_over_a_point_is_the_pinned_closed_form() {
    for mu in [0.0, 0.6] {
        let (x, y) = (0.8, 1e-8);
        // The point lies on the +y side, so it pushes from below: obstacle on the right.
        let s = spec(
            Surface::Point { p: [x, y] },
            WhiskerPoint::Interior,
            mu,
            1.0,
            -1.0,
            1.0,
        );
        let sol = solve_reference(
            &clamp(0.0),
            &s,
            Unknowns {
                sigma: x,
                ..Default::default()
            },
        )
        .unwrap();
        let sa = small_angle::over_point(x, y);
        assert!(
            rel(-sol.x.m0, sa.kappa()) < 1e-6,
            "μ={mu}: κ {} vs {}",
            -sol.x.m0,
            sa.kappa()
        );
        assert!(
            rel(sol.x.force[1], sa.force_y()) < 1e-6,
            "μ={mu}: F_y {} vs {}",
            sol.x.force[1],
            sa.force_y()
        );
        assert!(rel(1.0 - sol.x.sigma, sa.eps) < 1e-6);
        assert!(sol.normal > 0.0);
        // The force leans by the friction angle: |T| = μN.
        assert!((sol.tangential.abs() - mu * sol.normal).abs() < 1e-12 * sol.normal);
    }
}

#[test]
fn tiny_rotation_against_a_point_is_eq_43() {
    // A base rotated by θ against a fixed point at distance 1 − ε: κ = 3εθ/(1 − ε).
    let (eps, theta) = (0.2, 1e-8);
    let p = [1.0 - eps, 0.0];
    let c = Clamp {
        angle: theta,
        ..clamp(0.0)
    };
    // The point holds the whisker back from protraction: obstacle on the left.
    let s = spec(
        Surface::Point { p },
        WhiskerPoint::Interior,
        0.0,
        1.0,
        1.0,
        1.0,
    );
    let sol = solve_reference(
        &c,
        &s,
        Unknowns {
            sigma: 1.0 - eps,
            ..Default::default()
        },
    )
    .unwrap();
    let want = 3.0 * eps * theta / (1.0 - eps);
    assert!(rel(-sol.x.m0, want) < 1e-6, "{} vs {want}", -sol.x.m0);
}

#[test]
fn tiny_deflection_tangent_to_a_line_is_the_clamped_closed_form() {
    let scale = 1e-8;
    let sa0 = small_angle::tangent_to_line(-0.02, 0.05, SIGMA_TIP)
        .expect("a small-angle tangent solution");
    let (y0, slope) = (-0.02 * scale, 0.05 * scale);
    let sa = small_angle::tangent_to_line(y0, slope, SIGMA_TIP).unwrap();
    assert!((sa.eps - sa0.eps).abs() < 1e-9, "linear in the amplitude");
    let norm = (1.0 + slope * slope).sqrt();
    let d = [1.0 / norm, slope / norm];
    let side = sa.force_y().signum();
    let n = [-side * d[1], side * d[0]];
    for mu in [0.0, 0.5] {
        let s = spec(
            Surface::Line { p: [0.0, y0], d, n },
            WhiskerPoint::Interior,
            mu,
            1.0,
            1.0,
            1.0,
        );
        let start = Unknowns {
            m0: 0.0,
            force: [0.0, sa.force_y()],
            sigma: 1.0 - sa.eps,
        };
        let sol = solve_reference(&clamp(0.0), &s, start).unwrap();
        assert!(
            rel(-sol.x.m0, sa.kappa()) < 1e-6,
            "μ={mu}: κ {} vs {}",
            -sol.x.m0,
            sa.kappa()
        );
        assert!(rel(1.0 - sol.x.sigma, sa.eps) < 1e-6);
        assert!(sol.normal > 0.0);
    }
}

#[test]
fn tiny_deflection_tangent_to_a_circle_is_the_pinned_closed_form() {
    let (r, delta, x) = (0.05, 1e-8, 0.75);
    // A pole below the whisker overlapping its rest line by δ pushes it up.
    let (xc, yc) = (x, -(r - delta));
    let sa = small_angle::tangent_to_circle(xc, yc, r, 1.0, SIGMA_TIP).expect("tangent solution");
    let s = spec(
        Surface::Circle { c: [xc, yc], r },
        WhiskerPoint::Interior,
        0.3,
        1.0,
        -1.0,
        1.0,
    );
    let start = Unknowns {
        m0: 0.0,
        force: [0.0, sa.force_y()],
        sigma: 1.0 - sa.eps,
    };
    let sol = solve_reference(&clamp(0.0), &s, start).unwrap();
    assert!(
        rel(-sol.x.m0, sa.kappa()) < 1e-6,
        "κ {} vs {}",
        -sol.x.m0,
        sa.kappa()
    );
    assert!(rel(1.0 - sol.x.sigma, sa.eps) < 1e-6);
}

#[test]
fn tiny_deflection_of_the_tip_on_a_line_is_the_pinned_closed_form() {
    // A steep face crossing the rest line just before the tip (obstacle above it).
    let slope = -0.5;
    let y_tip = -1e-8;
    let y0 = y_tip - slope * SIGMA_TIP;
    let norm = (1.0 + slope * slope).sqrt();
    let d = [1.0 / norm, slope / norm];
    let n = [d[1], -d[0]]; // pointing down, toward the whisker
    let s = spec(
        Surface::Line { p: [0.0, y0], d, n },
        WhiskerPoint::Tip,
        0.2,
        1.0,
        1.0,
        1.0,
    );
    let sa = small_angle::tip_on_line(y0, slope, SIGMA_TIP);
    let sol = solve_reference(&clamp(0.0), &s, Unknowns::default()).unwrap();
    assert!(
        rel(-sol.x.m0, sa.kappa()) < 1e-6,
        "κ {} vs {}",
        -sol.x.m0,
        sa.kappa()
    );
}

/// Continuation from a barely deflected contact to a strongly deflected one, by scaling the
/// geometry with λ from 0 to 1.
fn continue_to(
    c: &Clamp,
    make: impl Fn(f64) -> ContactSpec,
    start: Unknowns,
    integ: Integrator,
) -> Solution {
    let mut x = start;
    let mut sol = None;
    for k in 1..=40 {
        let lam = k as f64 / 40.0;
        let s = make(lam);
        let next = solve(c, &s, x, integ).unwrap_or_else(|e| panic!("λ = {lam}: {e}"));
        x = next.x;
        sol = Some(next);
    }
    sol.unwrap()
}

/// Large-deflection cases.
/// A named case: clamp, contact family over λ ∈ (0, 1], initial guess.
type Case = (String, Clamp, Box<dyn Fn(f64) -> ContactSpec>, Unknowns);

fn large_cases() -> Vec<Case> {
    let mut out: Vec<Case> = Vec::new();
    for a in [0.0, 0.3] {
        for (mu, dir) in [(0.0, 1.0), (0.4, 1.0), (0.4, -1.0)] {
            // Vertex: a point pushed 0.06 L off the rest shape at arc 0.82.
            let (p0, n0) = rest(a, 0.82);
            out.push((
                format!("vertex A={a} μ={mu} dir={dir}"),
                clamp(a),
                Box::new(move |lam: f64| {
                    let p = [p0[0] + 0.06 * lam * n0[0], p0[1] + 0.06 * lam * n0[1]];
                    spec(
                        Surface::Point { p },
                        WhiskerPoint::Interior,
                        mu,
                        dir,
                        -1.0,
                        1.0,
                    )
                }),
                Unknowns {
                    sigma: 0.82,
                    ..Default::default()
                },
            ));
            // Pole: radius 0.05, overlapping the rest shape by up to 0.05 L at arc 0.75.
            let (q0, m0) = rest(a, 0.75);
            let r = 0.05;
            out.push((
                format!("circle A={a} μ={mu} dir={dir}"),
                clamp(a),
                Box::new(move |lam: f64| {
                    let back = r - 0.05 * lam.max(1e-6);
                    let c = [q0[0] - back * m0[0], q0[1] - back * m0[1]];
                    spec(
                        Surface::Circle { c, r },
                        WhiskerPoint::Interior,
                        mu,
                        dir,
                        -1.0,
                        1.0,
                    )
                }),
                Unknowns {
                    sigma: 0.75,
                    ..Default::default()
                },
            ));
        }
    }
    // Face: a line tangent near the tip, rotated and shifted by up to 0.15 rad and the matching
    // offset (small-angle family scaled up), straight whisker.
    for (mu, dir) in [(0.0, 1.0), (0.4, 1.0), (0.4, -1.0)] {
        let sa = small_angle::tangent_to_line(-0.02, 0.05, SIGMA_TIP).unwrap();
        let side = sa.force_y().signum();
        out.push((
            format!("face μ={mu} dir={dir}"),
            clamp(0.0),
            Box::new(move |lam: f64| {
                let lam = lam.max(1e-4);
                let (y0, slope) = (-0.02 * 3.0 * lam, 0.05 * 3.0 * lam);
                let norm = (1.0 + slope * slope).sqrt();
                let d = [1.0 / norm, slope / norm];
                spec(
                    Surface::Line {
                        p: [0.0, y0],
                        d,
                        n: [-side * d[1], side * d[0]],
                    },
                    WhiskerPoint::Interior,
                    mu,
                    dir,
                    1.0,
                    1.0,
                )
            }),
            Unknowns {
                sigma: 1.0 - sa.eps,
                ..Default::default()
            },
        ));
    }
    out
}

#[test]
fn shooting_and_collocation_agree_on_large_deflections() {
    for (name, c, make, start) in large_cases() {
        let shoot = continue_to(&c, &make, start, Integrator::Adaptive(1e-13));
        let s = make(1.0);
        assert!(
            shoot.end.max_deflection > 0.05,
            "{name}: not a large deflection ({})",
            shoot.end.max_deflection
        );
        assert!(
            shoot.normal > 0.0,
            "{name}: the obstacle pulls (N = {})",
            shoot.normal
        );
        let col = solve_collocation(&c, &s, shoot.x, 64).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (k1, k2) = (-shoot.x.m0, -col.x.m0);
        assert!(
            (k1 - k2).abs() < 1e-8 * k1.abs(),
            "{name}: κ shooting {k1} vs collocation {k2}"
        );
        assert!((shoot.x.sigma - col.x.sigma).abs() < 1e-9, "{name}: σ_c");
        // Two different collocation resolutions agree too (the independent method converged).
        let col2 = solve_collocation(&c, &s, shoot.x, 80).unwrap();
        assert!((col2.x.m0 - col.x.m0).abs() < 1e-10 * k1.abs(), "{name}");
    }
}

#[test]
fn runtime_integrator_error_is_small() {
    // The run-time solver (RK4, geometric grid) against the reference on the same cases: the
    // figure quoted in BENCHMARKS.md.
    let mut worst: f64 = 0.0;
    for (name, c, make, start) in large_cases() {
        let reference = continue_to(&c, &make, start, Integrator::Adaptive(1e-13));
        let runtime =
            solve_runtime(&c, &make(1.0), reference.x).unwrap_or_else(|e| panic!("{name}: {e}"));
        worst = worst.max(rel(runtime.x.m0, reference.x.m0));
    }
    println!("run-time statics: worst relative κ error {worst:.2e}");
    assert!(worst < 2e-6, "{worst}");
}

#[test]
fn rates_are_the_derivatives_of_the_solution_path() {
    // Rotate the base and translate the obstacle; the tangent must match finite differences of
    // converged solutions.
    for (name, c0, make, start) in large_cases().into_iter().step_by(3) {
        let base = continue_to(&c0, &make, start, Integrator::Adaptive(1e-13));
        let s = make(1.0);
        let motion = Motion {
            base_velocity: [0.01, -0.02],
            angle_rate: 0.7,
            surface_velocity: [0.03, 0.01],
        };
        let rates = base.rates(&c0, &s, &motion);
        let h = 1e-6;
        let at = |t: f64| {
            let c = Clamp {
                base: [
                    c0.base[0] + motion.base_velocity[0] * t,
                    c0.base[1] + motion.base_velocity[1] * t,
                ],
                angle: c0.angle + motion.angle_rate * t,
                ..c0
            };
            let mut sp = s;
            let v = motion.surface_velocity;
            sp.surface = match s.surface {
                Surface::Point { p } => Surface::Point {
                    p: [p[0] + v[0] * t, p[1] + v[1] * t],
                },
                Surface::Line { p, d, n } => Surface::Line {
                    p: [p[0] + v[0] * t, p[1] + v[1] * t],
                    d,
                    n,
                },
                Surface::Circle { c, r } => Surface::Circle {
                    c: [c[0] + v[0] * t, c[1] + v[1] * t],
                    r,
                },
            };
            solve_reference(&c, &sp, base.x).unwrap()
        };
        let (p, m) = (at(h), at(-h));
        let fd_m0 = (p.x.m0 - m.x.m0) / (2.0 * h);
        let fd_sigma = (p.x.sigma - m.x.sigma) / (2.0 * h);
        let fd_n = (p.normal - m.normal) / (2.0 * h);
        assert!(
            (rates.m0 - fd_m0).abs() < 1e-6 * (1.0 + fd_m0.abs()),
            "{name}: ṁ₀ {} vs {fd_m0}",
            rates.m0
        );
        assert!(
            (rates.sigma - fd_sigma).abs() < 1e-6 * (1.0 + fd_sigma.abs()),
            "{name}: σ̇ {} vs {fd_sigma}",
            rates.sigma
        );
        assert!(
            (rates.normal - fd_n).abs() < 1e-5 * (1.0 + fd_n.abs()),
            "{name}: Ṅ {} vs {fd_n}",
            rates.normal
        );
    }
}

#[test]
fn a_continued_solve_from_a_close_guess_is_the_converged_solution() {
    // The run-time track accepts a Newton step without checking it when the step is below
    // 1e-5 of the load (its quadratic remainder below the run-time integrator's own error, 3e-7):
    // from a guess off by the predictor's typical miss, κ must match the converged solution far
    // below that. The rates of such a knot come from the Jacobian at the guess and are off by
    // about 16 times the step (measured: ≤ 8e-5 relative); a larger acceptance threshold (1e-4)
    // makes it 5e-4 and κ's error 2e-7, which this test rejects.
    use whisker_emu::model::statics::solve_runtime_continued;
    let motion = Motion {
        base_velocity: [0.0, 0.0],
        angle_rate: 1.0,
        surface_velocity: [0.0, 0.0],
    };
    let (mut worst_m0, mut worst_rate): (f64, f64) = (0.0, 0.0);
    for (name, c, make, start) in large_cases() {
        let s = make(1.0);
        let reference = continue_to(&c, &make, start, Integrator::Adaptive(1e-13));
        let once = solve_runtime(&c, &s, reference.x).unwrap();
        let full = solve_runtime(&c, &s, once.x).unwrap();
        let full_rates = full.rates(&c, &s, &motion);
        for delta in [2e-6, 5e-6, 1e-5, 3e-5, 1e-4] {
            let guess = Unknowns {
                m0: full.x.m0 * (1.0 + delta),
                force: [
                    full.x.force[0] * (1.0 - delta),
                    full.x.force[1] * (1.0 + delta),
                ],
                sigma: full.x.sigma + delta,
            };
            let sol = solve_runtime_continued(&c, &s, guess)
                .unwrap_or_else(|e| panic!("{name}, δ {delta}: {e}"));
            let r = sol.rates(&c, &s, &motion);
            worst_m0 = worst_m0.max(rel(sol.x.m0, full.x.m0));
            worst_rate = worst_rate.max(rel(r.m0, full_rates.m0));
        }
    }
    println!(
        "continued from a close guess: κ within {worst_m0:.2e}, dκ/dt within {worst_rate:.2e}"
    );
    assert!(
        worst_m0 < 1e-8 && worst_rate < 2e-4,
        "{worst_m0} {worst_rate}"
    );
}
