//! Bessel functions of integer order 0‥=4 of a positive real argument: J, Y and the
//! exponentially scaled modified functions e^{-z}·I and e^{z}·K.
//!
//! The cone's mode shapes are V(s) = s⁻¹·[c₁J₂ + c₂Y₂ + c₃I₂ + c₄K₂](2√(κs)) and their
//! derivatives need orders up to 4 (order 1 enters the κ-derivatives used for the exact
//! normalization). Sources of each family:
//! - J, Y: `libm` (the musl/fdlibm algorithms); Y of order ≥ 2 by upward recurrence, which is
//!   stable for Y.
//! - e^{-z}I_n: the power series (all terms positive, so no cancellation) for z < 17, the
//!   Hankel asymptotic expansion (DLMF 10.40.1) beyond, where its smallest term is below 1e-16.
//! - e^{z}K_n: for z < 17 the integral e^{z}K_ν(z) = ∫₀^∞ e^{-z(cosh t − 1)} cosh νt dt
//!   (DLMF 10.32.9) by the trapezoidal rule, which converges geometrically for this analytic,
//!   double-exponentially decaying integrand (step 1/8 gives full double precision); the
//!   asymptotic expansion (DLMF 10.40.2) beyond. Orders ≥ 2 by upward recurrence, stable for K.
//!
//! Accuracy is tested against tabulated values (Abramowitz & Stegun, Tables 9.1, 9.8, 9.9).

/// Highest order held by a [`BesselSet`].
pub const MAX_ORDER: usize = 4;

/// Below this argument the series/integral forms are used, above it the asymptotic expansions.
const ASYMPTOTIC_FROM: f64 = 17.0;

/// J_n, Y_n, e^{-z}I_n and e^{z}K_n for n = 0‥=4 at one argument z > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BesselSet {
    /// Argument z.
    pub z: f64,
    /// J_n(z).
    pub j: [f64; MAX_ORDER + 1],
    /// Y_n(z).
    pub y: [f64; MAX_ORDER + 1],
    /// e^{-z}·I_n(z).
    pub i_scaled: [f64; MAX_ORDER + 1],
    /// e^{z}·K_n(z).
    pub k_scaled: [f64; MAX_ORDER + 1],
}

impl BesselSet {
    /// Evaluates all four families at `z`. `z` must be finite and positive (checked in debug
    /// builds; callers own the domain).
    pub fn new(z: f64) -> Self {
        debug_assert!(
            z.is_finite() && z > 0.0,
            "Bessel argument {z} outside (0, ∞)"
        );
        let mut j = [0.0; MAX_ORDER + 1];
        j[0] = libm::j0(z);
        j[1] = libm::j1(z);
        for (n, jn) in j.iter_mut().enumerate().skip(2) {
            *jn = libm::jn(n as i32, z);
        }
        let mut y = [0.0; MAX_ORDER + 1];
        y[0] = libm::y0(z);
        y[1] = libm::y1(z);
        for n in 1..MAX_ORDER {
            y[n + 1] = (2.0 * n as f64 / z) * y[n] - y[n - 1];
        }
        Self {
            z,
            j,
            y,
            i_scaled: i_scaled_all(z),
            k_scaled: k_scaled_all(z),
        }
    }
}

/// e^{-z}·I_n(z) for n = 0‥=4.
pub fn i_scaled_all(z: f64) -> [f64; MAX_ORDER + 1] {
    let mut out = [0.0; MAX_ORDER + 1];
    if z >= ASYMPTOTIC_FROM {
        for (n, o) in out.iter_mut().enumerate() {
            *o = i_scaled_asymptotic(n as u32, z);
        }
    } else {
        // Series for the two highest orders, then the downward recurrence
        // I_{n-1} = I_{n+1} + (2n/z) I_n, which is stable for I.
        let scale = (-z).exp();
        out[MAX_ORDER] = i_series(MAX_ORDER as u32, z) * scale;
        out[MAX_ORDER - 1] = i_series(MAX_ORDER as u32 - 1, z) * scale;
        for n in (1..MAX_ORDER).rev() {
            out[n - 1] = out[n + 1] + (2.0 * n as f64 / z) * out[n];
        }
    }
    out
}

/// e^{z}·K_n(z) for n = 0‥=4.
pub fn k_scaled_all(z: f64) -> [f64; MAX_ORDER + 1] {
    let mut out = [0.0; MAX_ORDER + 1];
    let (k0, k1) = if z >= ASYMPTOTIC_FROM {
        (k_scaled_asymptotic(0, z), k_scaled_asymptotic(1, z))
    } else {
        k01_scaled_trapezoid(z)
    };
    out[0] = k0;
    out[1] = k1;
    for n in 1..MAX_ORDER {
        out[n + 1] = out[n - 1] + (2.0 * n as f64 / z) * out[n];
    }
    out
}

/// Power series I_n(z) = Σ_k (z/2)^{2k+n} / (k!(k+n)!) (DLMF 10.25.2); every term is positive.
fn i_series(n: u32, z: f64) -> f64 {
    let x = 0.5 * z;
    let mut term = 1.0;
    for m in 1..=n {
        term *= x / m as f64;
    }
    let mut sum = term;
    let x2 = x * x;
    let mut k = 1.0;
    loop {
        term *= x2 / (k * (k + n as f64));
        sum += term;
        if term <= 1e-17 * sum {
            return sum;
        }
        k += 1.0;
    }
}

/// Hankel expansion e^{-z}I_ν(z) ~ (2πz)^{-1/2} Σ_k (−1)^k a_k(ν)/z^k (DLMF 10.40.1), summed
/// until the terms stop decreasing or fall below 1e-17.
fn i_scaled_asymptotic(n: u32, z: f64) -> f64 {
    asymptotic_sum(n, z, -1.0) / (2.0 * std::f64::consts::PI * z).sqrt()
}

/// Hankel expansion e^{z}K_ν(z) ~ (π/2z)^{1/2} Σ_k a_k(ν)/z^k (DLMF 10.40.2).
fn k_scaled_asymptotic(n: u32, z: f64) -> f64 {
    asymptotic_sum(n, z, 1.0) * (std::f64::consts::PI / (2.0 * z)).sqrt()
}

fn asymptotic_sum(n: u32, z: f64, sign: f64) -> f64 {
    let mu = 4.0 * (n as f64) * (n as f64);
    let mut term = 1.0f64;
    let mut sum = 1.0;
    for k in 1..200 {
        let odd = (2 * k - 1) as f64;
        let next = sign * term * (mu - odd * odd) / (k as f64 * 8.0 * z);
        if next.abs() >= term.abs() {
            break;
        }
        term = next;
        sum += term;
        if term.abs() <= 1e-17 * sum.abs() {
            break;
        }
    }
    sum
}

/// e^{z}K₀(z) and e^{z}K₁(z) by the trapezoidal rule on
/// ∫₀^∞ e^{-z(cosh t − 1)} cosh νt dt (DLMF 10.32.9).
fn k01_scaled_trapezoid(z: f64) -> (f64, f64) {
    const H: f64 = 0.125;
    let (mut s0, mut s1) = (0.5, 0.5);
    let mut m = 1.0;
    loop {
        let t = m * H;
        let half = (0.5 * t).sinh();
        let decay = (-2.0 * z * half * half).exp();
        let f0 = decay;
        let f1 = decay * t.cosh();
        s0 += f0;
        s1 += f1;
        if f1 <= 1e-18 * s1 {
            return (H * s0, H * s1);
        }
        m += 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (z, n, J_n, Y_n, e^{-z}I_n, e^{z}K_n). Values of Abramowitz & Stegun Tables 9.1, 9.8 and
    /// 9.9 where they tabulate them, here to 17 digits (mpmath at 30 digits, DLMF §10).
    #[rustfmt::skip]
    #[allow(clippy::excessive_precision)]
    const REFERENCE: &[(f64, usize, f64, f64, f64, f64)] = &[
        (0.01, 0, 0.99997500015624957, -3.005455637083646, 0.9900745851497075, 4.7686940285444619),
        (0.01, 1, 0.0049999375002604161, -63.678596282060656, 0.0049503110471182756, 100.97864845824005),
        (0.01, 2, 1.2499895833658854e-5, -12732.713800775048, 1.2375726052377899e-5, 20200.498385676555),
        (0.01, 3, 2.083320312532552e-8, -5093021.841713737, 2.062616711616872e-8, 8080300.3329190801),
        (0.01, 4, 2.60415364586046e-11, -3055800372.3144414, 2.5782676666891923e-11, 4848200400.2498337),
        (0.1, 0, 0.99750156206604003, -1.5342386513503668, 0.9071009257823011, 2.6823261022628944),
        (0.1, 1, 0.049937526036241998, -6.458951094702027, 0.045298446808809325, 10.890182683049697),
        (0.1, 2, 0.0012489586587999188, -127.64478324269017, 0.0011319896061145963, 220.48597976325683),
        (0.1, 3, 2.0820315754756261e-5, -5099.3323786129049, 1.8862564225473262e-5, 8830.3293732133227),
        (0.1, 4, 2.6028648545684032e-7, -305832.2979335316, 2.3575258620054605e-7, 530040.24837256262),
        (1.0, 0, 0.76519768655796655, 0.088256964215676958, 0.46575960759364044, 1.144463079806895),
        (1.0, 1, 0.44005058574493352, -0.78121282130028872, 0.20791041534970845, 1.6361534862632582),
        (1.0, 2, 0.11490348493190048, -1.6506826068162544, 0.049938776894223539, 4.4167700523334115),
        (1.0, 3, 0.019563353982668406, -5.8215176059647288, 0.0081553077728142938, 19.303233695596904),
        (1.0, 4, 0.002476638964109955, -33.278423028972119, 0.0010069302573377759, 120.23617222591484),
        (2.5, 0, -0.048383776468197996, 0.49807035961523189, 0.27004644161220274, 0.75954869032809958),
        (2.5, 1, 0.49709410246427404, 0.1459181379667858, 0.20658464953126655, 0.90017442390787809),
        (2.5, 2, 0.44605905843961723, -0.38133584924180325, 0.1047787219871895, 1.479688229454402),
        (2.5, 3, 0.21660039103911352, -0.756055496753671, 0.03893869435176336, 3.2676755910349214),
        (2.5, 4, 0.073781880054255233, -1.4331973429670071, 0.011325855542957431, 9.3221096479382133),
        (5.0, 0, -0.1775967713143383, -0.30851762524903378, 0.18354081260932835, 0.54780756431351899),
        (5.0, 1, -0.32757913759146522, 0.14786314339122684, 0.16397226694454236, 0.60027385878831258),
        (5.0, 2, 0.046565116277752216, 0.36766288260552452, 0.11795190583151141, 0.78791710782884402),
        (5.0, 3, 0.36483123061366699, 0.14626716269319277, 0.069610742279333229, 1.2306075450513878),
        (5.0, 4, 0.39123236045864818, -0.19214228737369319, 0.034419015096311536, 2.2646461618905094),
        (10.0, 0, -0.24593576445134834, 0.055671167283599391, 0.12783333716342861, 0.39163193443659867),
        (10.0, 1, 0.043472746168861437, 0.24901542420695388, 0.12126268138445552, 0.41076657059578875),
        (10.0, 2, 0.25463031368512062, -0.0058680824422086146, 0.1035808008865375, 0.47378524855575642),
        (10.0, 3, 0.058379379305186812, -0.25136265718383733, 0.079830361029840517, 0.60028067001809132),
        (10.0, 4, -0.21960268610200854, -0.14494951186809378, 0.055682584268633193, 0.83395365056661121),
        (16.9, 0, -0.1787833878912191, -0.075431547555803098, 0.097786851752245882, 0.30268716862920032),
        (16.9, 1, -0.080749254250142217, 0.17663144309012706, 0.094848151499850436, 0.31151712791728461),
        (16.9, 2, 0.16922726312788866, 0.096334676915581448, 0.086562218438654115, 0.33955310092710382),
        (16.9, 3, 0.12080304433958332, -0.15383033612785926, 0.074360052461115734, 0.39188472576985356),
        (16.9, 4, -0.12633860833277032, -0.15094899743434805, 0.060162199813405925, 0.47868377279805775),
        (17.1, 0, -0.15928533153226547, -0.10881904730042977, 0.097204360765183927, 0.30093648879390775),
        (17.1, 1, -0.11351884829143492, 0.15617391314836502, 0.094317890820475747, 0.30961406497475905),
        (17.1, 2, 0.14600827325256548, 0.12708500205462451, 0.086173028505479162, 0.33714866013598483),
        (17.1, 3, 0.14767283033881866, -0.12644642728763414, 0.074160457251942609, 0.38847924863229936),
        (17.1, 4, -0.0941932450635063, -0.17145216952396982, 0.060151815434622106, 0.4734571684280197),
        (25.0, 0, 0.096266783275958116, -0.12724943226800614, 0.080196773547436708, 0.24943660457559669),
        (25.0, 1, -0.1253502495802899, -0.09882996478323741, 0.078576113319292772, 0.25437732954208525),
        (25.0, 2, -0.10629480324238131, 0.11934303508534715, 0.073910684481893287, 0.26978679093896351),
        (25.0, 3, 0.1083430810615089, 0.11792485039689295, 0.066750403802189846, 0.29754321609231941),
        (25.0, 4, 0.13229714269714344, -0.091041070990092836, 0.057890587569367724, 0.34119716280112017),
        (50.0, 0, 0.055812327669251815, -0.098064995470077079, 0.056561626647454193, 0.17680715585742934),
        (50.0, 1, -0.097511828125175138, -0.056795668562014768, 0.0559931238928954, 0.17856655855881557),
        (50.0, 2, -0.059712800794258821, 0.095793168727596488, 0.054321901691738377, 0.18394981819978196),
        (50.0, 3, 0.092734804061634432, 0.064459122060222487, 0.05164737175755633, 0.19328254401479813),
        (50.0, 4, 0.070840977281654952, -0.08805807408036979, 0.048124217080831617, 0.20714372348155774),
        (200.0, 0, -0.015437439930565092, -0.054265775249817911, 0.028227159949111916, 0.088567458339296658),
        (200.0, 1, -0.054304538182378223, 0.015301824580389989, 0.028156503394832918, 0.08878860158500368),
        (200.0, 2, 0.014894394548741309, 0.054418793495621811, 0.027945594915163586, 0.089455344355146695),
        (200.0, 3, 0.054602426073353049, -0.014213448710477553, 0.027597591496529646, 0.090577708472106614),
        (200.0, 4, -0.013256321766540718, -0.054845196956936137, 0.027117667170267697, 0.092172675609309893),
    ];

    #[test]
    fn matches_tabulated_values() {
        for &(z, n, j, y, i, k) in REFERENCE {
            let b = BesselSet::new(z);
            // J and Y oscillate: their error is absolute, relative to the envelope ~ 1/√z.
            let envelope = (2.0 / (std::f64::consts::PI * z)).sqrt().max(j.abs());
            assert!(
                (b.j[n] - j).abs() <= 4e-15 * envelope,
                "J_{n}({z}) = {} vs {j}",
                b.j[n]
            );
            assert!(
                (b.y[n] - y).abs() <= 4e-15 * y.abs().max(envelope),
                "Y_{n}({z}) = {} vs {y}",
                b.y[n]
            );
            assert!(
                (b.i_scaled[n] / i - 1.0).abs() <= 4e-15,
                "e^-z I_{n}({z}) = {} vs {i}",
                b.i_scaled[n]
            );
            assert!(
                (b.k_scaled[n] / k - 1.0).abs() <= 4e-15,
                "e^z K_{n}({z}) = {} vs {k}",
                b.k_scaled[n]
            );
        }
    }

    #[test]
    fn wronskians_hold_across_the_range() {
        // DLMF 10.5.2: J_{n+1}Y_n − J_nY_{n+1} = 2/(πz); 10.28.2: I_nK_{n+1} + I_{n+1}K_n = 1/z.
        let mut z = 1e-3;
        while z < 500.0 {
            let b = BesselSet::new(z);
            for n in 0..MAX_ORDER {
                let wj = b.j[n + 1] * b.y[n] - b.j[n] * b.y[n + 1];
                let scale = 2.0 / (std::f64::consts::PI * z);
                let size = (b.j[n + 1] * b.y[n]).abs().max((b.j[n] * b.y[n + 1]).abs());
                assert!(
                    (wj - scale).abs() <= 1e-14 * size.max(scale),
                    "JY Wronskian n={n} z={z}"
                );
                let wi = b.i_scaled[n] * b.k_scaled[n + 1] + b.i_scaled[n + 1] * b.k_scaled[n];
                assert!(
                    (wi * z - 1.0).abs() <= 2e-15 * (1.0 + n as f64),
                    "IK Wronskian n={n} z={z}: {}",
                    wi * z
                );
            }
            z *= 1.07;
        }
    }

    #[test]
    fn continuous_across_the_method_switch() {
        // The largest argument below the switch: both sides must agree to rounding.
        let below = BesselSet::new(ASYMPTOTIC_FROM - 4e-15);
        let above = BesselSet::new(ASYMPTOTIC_FROM);
        for n in 0..=MAX_ORDER {
            assert!((below.i_scaled[n] / above.i_scaled[n] - 1.0).abs() < 2e-15);
            assert!((below.k_scaled[n] / above.k_scaled[n] - 1.0).abs() < 2e-15);
        }
    }
}
