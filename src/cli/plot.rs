//! The `--plot` of `simulate`: κ, dκ/dt and the contact phases over time for up to six whiskers,
//! and whisker profiles among the obstacles, as SVG or PNG.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use whisker_emu::engine::stepper::Stepper;
use whisker_emu::model::contact::{Obstacle, Shape, V2};
use whisker_emu::model::simulation::{PhaseKind, Scene};

const MAX_SERIES: usize = 6;
const MAX_PROFILES: usize = 24;

/// Time series and profiles gathered while simulating.
pub struct Recording {
    names: Vec<String>,
    t: Vec<f64>,
    kappa: Vec<Vec<f64>>,
    dkappa: Vec<Vec<f64>>,
    phase: Vec<Vec<f64>>,
    profiles: Vec<(f64, usize, Vec<V2>)>,
    frames: usize,
    /// Frame of each whisker's first contact.
    first_contact: Vec<Option<usize>>,
}

impl Recording {
    /// An empty recording for these whiskers.
    pub fn new(names: &[String]) -> Self {
        let n = names.len();
        Self {
            first_contact: vec![None; n],
            names: names.to_vec(),
            t: Vec::new(),
            kappa: vec![Vec::new(); n],
            dkappa: vec![Vec::new(); n],
            phase: vec![Vec::new(); n],
            profiles: Vec::new(),
            frames: 0,
        }
    }

    /// Adds a published frame; keeps a whisker profile at every event and every 100th frame.
    pub fn push(&mut self, t: f64, stepper: &Stepper) {
        let frame = stepper.frame();
        self.t.push(t);
        for (i, s) in frame.iter().enumerate().take(self.names.len()) {
            self.kappa[i].push(s.kappa_per_m);
            self.dkappa[i].push(s.dkappa_per_m_s);
            self.phase[i].push(match s.phase {
                PhaseKind::Free => 0.0,
                PhaseKind::Rolling => 1.0,
                PhaseKind::Sliding => 2.0,
            });
            if s.phase != PhaseKind::Free && self.first_contact[i].is_none() {
                self.first_contact[i] = Some(self.frames);
            }
            // Profiles: at events, and now and then while in contact (or for the first
            // whisker, in air).
            let keep =
                s.events != 0 || (self.frames % 100 == 0 && (s.phase != PhaseKind::Free || i == 0));
            if keep && self.profiles.len() < MAX_PROFILES * 4 {
                self.profiles.push((t, i, stepper.profile(i)));
            }
        }
        self.frames += 1;
    }
}

impl Recording {
    /// The whiskers to draw: up to six, those that touched something first (by time of first
    /// contact), then the first ones in order.
    fn selected(&self) -> Recording {
        let mut order: Vec<usize> = (0..self.names.len())
            .filter(|&i| self.first_contact[i].is_some())
            .collect();
        order.sort_by_key(|&i| (self.first_contact[i], i));
        for i in 0..self.names.len() {
            if order.len() >= MAX_SERIES {
                break;
            }
            if !order.contains(&i) {
                order.push(i);
            }
        }
        order.truncate(MAX_SERIES);
        let pick = |v: &Vec<Vec<f64>>| order.iter().map(|&i| v[i].clone()).collect();
        let profiles = self
            .profiles
            .iter()
            .filter_map(|(t, i, p)| {
                order
                    .iter()
                    .position(|j| j == i)
                    .map(|k| (*t, k, p.clone()))
            })
            .take(MAX_PROFILES)
            .collect();
        Recording {
            names: order.iter().map(|&i| self.names[i].clone()).collect(),
            t: self.t.clone(),
            kappa: pick(&self.kappa),
            dkappa: pick(&self.dkappa),
            // Offset each whisker's phase line a little so that they do not hide each other.
            phase: order
                .iter()
                .enumerate()
                .map(|(k, &i)| self.phase[i].iter().map(|p| p + 0.08 * k as f64).collect())
                .collect(),
            profiles,
            frames: self.frames,
            first_contact: order.iter().map(|&i| self.first_contact[i]).collect(),
        }
    }
}

/// Checks that a plot path has a supported extension.
pub fn check_path(path: &Path) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("svg") | Some("png") => Ok(()),
        _ => bail!("--plot {}: use a .svg or .png file", path.display()),
    }
}

/// Registers a TrueType font for the plot's text: `WHISKER_EMU_FONT`, or a common system font.
fn register_font() -> Result<()> {
    let mut candidates: Vec<std::path::PathBuf> = Vec::new();
    if let Some(p) = std::env::var_os("WHISKER_EMU_FONT") {
        candidates.push(p.into());
    }
    for p in [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        "/Library/Fonts/Arial.ttf",
        "/System/Library/Fonts/Supplemental/Arial.ttf",
        "C:\\Windows\\Fonts\\arial.ttf",
    ] {
        candidates.push(p.into());
    }
    for p in &candidates {
        if let Ok(bytes) = std::fs::read(p) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Ok(());
            }
        }
    }
    bail!("plots need a TrueType font for their labels: set WHISKER_EMU_FONT=/path/to/font.ttf (e.g. install fonts-dejavu-core)")
}

/// Draws the recording into `path` (.svg or .png).
pub fn draw(path: &Path, rec: &Recording, scene: &Scene) -> Result<()> {
    check_path(path)?;
    if rec.t.is_empty() {
        bail!("nothing to plot: no frame was published");
    }
    register_font()?;
    let rec = &rec.selected();
    let size = (1600, 1000);
    let svg = path.extension().and_then(|e| e.to_str()) == Some("svg");
    let result = if svg {
        render(SVGBackend::new(path, size).into_drawing_area(), rec, scene)
    } else {
        render(
            BitMapBackend::new(path, size).into_drawing_area(),
            rec,
            scene,
        )
    };
    result.with_context(|| format!("drawing {}", path.display()))
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    rec: &Recording,
    scene: &Scene,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{x}");
    root.fill(&WHITE).map_err(e)?;
    let (left, right) = root.split_horizontally(980);
    let panels = left.split_evenly((3, 1));
    let (t0, t1) = (rec.t[0], *rec.t.last().unwrap_or(&rec.t[0]));
    let t1 = if t1 > t0 { t1 } else { t0 + 1e-3 };
    let series: [(&str, &Vec<Vec<f64>>); 3] = [
        ("base curvature κ [1/m]", &rec.kappa),
        ("dκ/dt [1/(m·s)]", &rec.dkappa),
        ("phase (0 free, 1 rolling, 2 sliding)", &rec.phase),
    ];
    for (panel, (label, data)) in panels.iter().zip(series) {
        let (lo, hi) = range(data.iter().flatten().copied());
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(70)
            .caption(label, ("sans-serif", 18))
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
        for (i, name) in rec.names.iter().enumerate() {
            let c = color(i);
            chart
                .draw_series(LineSeries::new(
                    rec.t.iter().copied().zip(data[i].iter().copied()),
                    c.stroke_width(1),
                ))
                .map_err(e)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    // Profiles among the obstacles, in mm.
    let pts: Vec<V2> = rec
        .profiles
        .iter()
        .flat_map(|(_, _, p)| p.iter().copied())
        .collect();
    let (mut xlo, mut xhi) = range(pts.iter().map(|p| p[0] * 1e3));
    let (mut ylo, mut yhi) = range(pts.iter().map(|p| p[1] * 1e3));
    let span = (xhi - xlo).max(yhi - ylo) * 1.1;
    let (cx, cy) = (0.5 * (xlo + xhi), 0.5 * (ylo + yhi));
    (xlo, xhi, ylo, yhi) = (
        cx - 0.5 * span,
        cx + 0.5 * span,
        cy - 0.5 * span * 1.6,
        cy + 0.5 * span * 1.6,
    );
    let mut chart = ChartBuilder::on(&right)
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(50)
        .caption("whisker profiles (quasi-static) [mm]", ("sans-serif", 18))
        .build_cartesian_2d(xlo..xhi, ylo..yhi)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("x [mm]")
        .y_desc("y [mm]")
        .draw()
        .map_err(e)?;
    let t_mid = 0.5 * (t0 + t1);
    for o in &scene.obstacles {
        draw_obstacle(&mut chart, o, t_mid, (xlo, xhi, ylo, yhi)).map_err(e)?;
    }
    for (t, i, p) in &rec.profiles {
        let shade = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let c = color(*i).mix(0.35 + 0.65 * shade);
        chart
            .draw_series(LineSeries::new(
                p.iter().map(|q| (q[0] * 1e3, q[1] * 1e3)),
                c.stroke_width(2),
            ))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

fn draw_obstacle<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    o: &Obstacle,
    t: f64,
    view: (f64, f64, f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let grey = RGBColor(120, 120, 120);
    let off = o.offset(t);
    match &o.shape {
        Shape::Polygon { vertices } => {
            let mut pts: Vec<(f64, f64)> = vertices
                .iter()
                .map(|v| ((v[0] + off[0]) * 1e3, (v[1] + off[1]) * 1e3))
                .collect();
            pts.push(pts[0]);
            chart.draw_series(std::iter::once(Polygon::new(
                pts.clone(),
                grey.mix(0.25).filled(),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(pts, grey)))?;
        }
        Shape::Circle { center, radius } => {
            let pts: Vec<(f64, f64)> = (0..=72)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::PI / 36.0;
                    (
                        (center[0] + off[0] + radius * a.cos()) * 1e3,
                        (center[1] + off[1] + radius * a.sin()) * 1e3,
                    )
                })
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(pts, grey.mix(0.4).filled())))?;
        }
        Shape::Wall { point, normal } => {
            let d = [-normal[1], normal[0]];
            let big = 10.0 * ((view.1 - view.0).abs() + (view.3 - view.2).abs()) * 1e-3;
            let p = [point[0] + off[0], point[1] + off[1]];
            let a = ((p[0] - big * d[0]) * 1e3, (p[1] - big * d[1]) * 1e3);
            let b = ((p[0] + big * d[0]) * 1e3, (p[1] + big * d[1]) * 1e3);
            let c = (
                (p[0] + big * d[0] - big * normal[0]) * 1e3,
                (p[1] + big * d[1] - big * normal[1]) * 1e3,
            );
            let dd = (
                (p[0] - big * d[0] - big * normal[0]) * 1e3,
                (p[1] - big * d[1] - big * normal[1]) * 1e3,
            );
            chart.draw_series(std::iter::once(Polygon::new(
                vec![a, b, c, dd],
                grey.mix(0.25).filled(),
            )))?;
        }
    }
    Ok(())
}
