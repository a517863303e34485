//! Every configuration key with its unit, default and meaning: what `whisker-emu config explain`
//! prints. A test checks that this table and the serde structs name the same keys.

/// One key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyDoc {
    /// Path, with `[]` for array entries (`whiskers[].length_mm`).
    pub key: &'static str,
    /// Unit, or `—`.
    pub unit: &'static str,
    /// Default, or `required` / `none`.
    pub default: &'static str,
    /// Meaning and allowed values.
    pub meaning: &'static str,
}

const fn k(
    key: &'static str,
    unit: &'static str,
    default: &'static str,
    meaning: &'static str,
) -> KeyDoc {
    KeyDoc {
        key,
        unit,
        default,
        meaning,
    }
}

/// All keys, in file order.
pub const KEYS: &[KeyDoc] = &[
    k("simulation.physics_rate_hz", "Hz", "20000", "physics rate; the fixed step is dt = 1/physics_rate_hz (1..=1000000)"),
    k("simulation.publish_rate_hz", "Hz", "1000", "rate of published frames; must divide physics_rate_hz"),
    k("simulation.modes", "—", "8", "vibration modes per whisker (1..=64)"),
    k("simulation.clock", "—", "\"realtime\"", "realtime (paced to the wall clock) | fast (as fast as possible) | lockstep (advances only on step commands)"),
    k("simulation.realtime_wait", "—", "\"sleep\"", "how the realtime clock waits for each frame's deadline: sleep (until shortly before it, then spin; light on the CPU; how shortly follows how late this machine wakes from sleep, 20 µs to 2 ms) | spin (all the way, holding one CPU busy: the lowest lateness on virtual machines and loaded hosts, where waking from sleep can take hundreds of µs)"),
    k("simulation.duration_s", "s", "none", "simulated duration; absent = until stopped (SIGINT/SIGTERM)"),
    k("simulation.statics_interval_ticks", "ticks", "200", "largest spacing of quasi-static solves in contact (the spacing adapts below it), 1..=10000"),
    k("simulation.statics_tolerance", "—", "1e-6", "estimated largest error of the quasi-static interpolation between solves, relative to the base moment (absolute in ε), (0, 0.1]"),
    k("simulation.drift_tolerance", "L", "0.002", "drift of the contact position ε after which the modes are re-projected, (0, 0.5)"),
    k("simulation.threads", "—", "0", "threads stepping the whiskers; 0 = one per core (results do not depend on it), 0..=256"),
    k("simulation.recall_equilibria", "—", "2048", "quasi-static equilibria remembered per whisker and recalled when the same problem (base angle, contact) comes back, as it does every cycle of periodic whisking against obstacles at rest; ~0.7 kB each, written as first used; 0 = solve every time, 0..=16384"),
    k("array.preset", "—", "none", "whisker-array preset: rat-right | rat-left | rat-both (Belli et al. 2018 average rat, 27 whiskers a side, named R_A1 … L_E6)"),
    k("array.tip_ratio", "—", "0.05", "tip radius / base radius of every preset whisker, (0, 0.5)"),
    k("array.youngs_modulus_gpa", "GPa", "3.0", "Young's modulus of every preset whisker, 1e-4..=1e4"),
    k("array.density_kg_m3", "kg/m³", "1140", "density of every preset whisker, 10..=1e5"),
    k("array.damping_ratio", "—", "0.1", "damping ratio of every preset whisker (one for all modes)"),
    k("whiskers[].name", "—", "required", "unique name; a preset whisker's name (e.g. R_C1) overrides only the keys given"),
    k("whiskers[].length_mm", "mm", "required", "real (arc) length of the whisker, (0, 1000]"),
    k("whiskers[].base_radius_um", "µm", "required", "base radius b, at least 1 µm and at most 0.05 × the cone length (slender)"),
    k("whiskers[].tip_radius_um", "µm", "0.05 × base radius", "tip radius; the ideal cone length is L = length·b/(b − r_tip)"),
    k("whiskers[].youngs_modulus_gpa", "GPa", "3.0", "Young's modulus E, 1e-4..=1e4"),
    k("whiskers[].density_kg_m3", "kg/m³", "1140", "density ρ, 10..=1e5"),
    k("whiskers[].damping_ratio", "—", "0.1", "damping ratio ζ, one for all modes"),
    k("whiskers[].base_position_mm", "mm", "[0.0, 0.0]", "base point in the whisking plane, relative to the array's base pose"),
    k("whiskers[].rest_angle_deg", "deg", "0.0", "base tangent angle at zero drive, counter-clockwise from +x"),
    k("whiskers[].intrinsic_curvature_per_mm", "1/mm", "0.0", "A of the rest shape y = A·x²; > 0 curls toward protraction; |A|·length ≤ 2"),
    k("whiskers[].plane_height_mm", "mm", "0.0", "height of the whisker's plane; it sees only obstacles whose height range contains it"),
    k("whiskers[].side", "—", "\"right\"", "right (protraction counter-clockwise) | left (protraction clockwise, the mirror image)"),
    k("whisking.kind", "—", "\"constant\"", "constant | sinusoid | trajectory | command; θ_b(t) = rest angle + drive(t), protraction +"),
    k("whisking.rate_deg_s", "deg/s", "required (constant)", "constant: turning rate from t = 0"),
    k("whisking.frequency_hz", "Hz", "required (sinusoid)", "sinusoid: frequency, (0, 1000]"),
    k("whisking.amplitude_deg", "deg", "required (sinusoid)", "sinusoid: amplitude, 0..=180"),
    k("whisking.offset_deg", "deg", "0.0", "sinusoid: offset"),
    k("whisking.phase_deg", "deg", "0.0", "sinusoid: phase; drive = offset + amplitude·sin(2πf·t + phase)"),
    k("whisking.file", "—", "required (trajectory)", "trajectory: CSV of t_s,angle_deg (piecewise linear), relative to the configuration file"),
    k("whisking.max_rate_deg_s", "deg/s", "2000.0", "command: rate limit of angle and velocity setpoints (also the limit when commands take over another drive)"),
    k("whisking.range_deg", "deg", "[-60.0, 60.0]", "command: allowed drive angle range [min, max]"),
    k("obstacles[].kind", "—", "required", "rectangle | polygon | circle | wall"),
    k("obstacles[].min_mm", "mm", "required (rectangle)", "rectangle: lower-left corner [x, y]"),
    k("obstacles[].max_mm", "mm", "required (rectangle)", "rectangle: upper-right corner [x, y]"),
    k("obstacles[].vertices_mm", "mm", "required (polygon)", "polygon: vertices [[x, y], …] of a convex polygon, either orientation"),
    k("obstacles[].center_mm", "mm", "required (circle)", "circle (vertical pole): center [x, y]"),
    k("obstacles[].radius_mm", "mm", "required (circle)", "circle: radius, > 0"),
    k("obstacles[].point_mm", "mm", "required (wall)", "wall (half-plane): a point on its surface"),
    k("obstacles[].normal", "—", "required (wall)", "wall: outward normal [x, y] (toward the free side; need not be unit)"),
    k("obstacles[].friction", "—", "0.0", "friction coefficient μ, 0..=5 (0.2–0.8 for real surfaces)"),
    k("obstacles[].velocity_mm_s", "mm/s", "[0.0, 0.0]", "constant velocity of the obstacle"),
    k("obstacles[].height_range_mm", "mm", "none (all planes)", "[min, max] heights the obstacle spans (2.5-D scenes)"),
    k("outlets.iceoryx2.enabled", "—", "false", "publish frames on iceoryx2 (zero-copy shared memory)"),
    k("outlets.iceoryx2.name", "—", "\"default\"", "services whisker_emu/<name>/state and whisker_emu/<name>/command"),
    k("outlets.ros2.enabled", "—", "false", "publish ROS 2 topics"),
    k("outlets.ros2.namespace", "—", "\"/whisker_emu\"", "topic namespace"),
    k("outlets.ros2.domain_id", "—", "0", "DDS domain; the ROS_DOMAIN_ID environment variable overrides it"),
    k("outlets.ros2.discovery", "—", "\"localhost\"", "localhost (loopback only) | subnet"),
    k("outlets.csv.enabled", "—", "false", "write every published frame to a CSV file (and commands to <stem>.commands.csv)"),
    k("outlets.csv.path", "—", "\"whisker-emu-{start_time}.csv\"", "CSV file; {start_time} becomes the UTC start time"),
    k("record.enabled", "—", "false", "record the run to MCAP"),
    k("record.path", "—", "\"recordings/{start_time}.mcap\"", "MCAP file; {start_time} becomes the UTC start time"),
    k("record.compression", "—", "\"zstd\"", "zstd | lz4 | none"),
    k("record.flush_interval_ms", "ms", "100", "how often the recording is flushed to disk"),
];

/// The entries whose key is `key` or starts with `key.` (or `key[]`).
pub fn matching(key: &str) -> Vec<&'static KeyDoc> {
    let norm: String = {
        // whiskers[3].x and whiskers.3.x → whiskers[].x
        let mut out = String::new();
        for part in key.split('.') {
            let name = part.split('[').next().unwrap_or(part);
            if name.parse::<usize>().is_ok() {
                out.push_str("[]");
                continue;
            }
            if !out.is_empty() {
                out.push('.');
            }
            out.push_str(name);
            if part.contains('[') {
                out.push_str("[]");
            }
        }
        out
    };
    KEYS.iter()
        .filter(|d| {
            d.key == norm
                || d.key.starts_with(&format!("{norm}."))
                || d.key.starts_with(&format!("{norm}[]"))
        })
        .collect()
}
