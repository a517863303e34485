//! CSV rows of published frames: a header line, then one row per whisker per published tick
//! (design §5). Floats are written in Rust's shortest round-trip form, so a CSV file holds the
//! exact values and two identical runs give identical bytes.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::engine::frame::Frame;
use crate::model::simulation::{event, flag, WhiskerSample};
use crate::outlets::{Outlet, OutletError, RunInfo};

/// The header line (without newline).
pub const HEADER: &str = "t_s,whisker,phase,contact_s,base_angle_rad,kappa_per_m,dkappa_per_m_s,moment_nm,kappa_qs_per_m,force_x_n,force_y_n,contact_x_m,contact_y_m,flags,event";

/// Writes `names` of the set `bits` joined by `|`.
fn write_bits(w: &mut impl Write, bits: u32, names: &[&str]) -> io::Result<()> {
    let mut first = true;
    for (i, name) in names.iter().enumerate() {
        if bits & (1 << i) != 0 {
            if !first {
                w.write_all(b"|")?;
            }
            w.write_all(name.as_bytes())?;
            first = false;
        }
    }
    Ok(())
}

/// Writes one row for whisker `name` at time `t_s`.
pub fn write_row(w: &mut impl Write, t_s: f64, name: &str, s: &WhiskerSample) -> io::Result<()> {
    write!(w, "{t_s},{name},{},", s.phase.name())?;
    if s.contact_s.is_finite() {
        write!(w, "{}", s.contact_s)?;
    }
    write!(
        w,
        ",{},{},{},{},{},{},{},",
        s.base_angle_rad,
        s.kappa_per_m,
        s.dkappa_per_m_s,
        s.moment_nm,
        s.kappa_qs_per_m,
        s.force_n[0],
        s.force_n[1]
    )?;
    if s.contact_point_m[0].is_finite() {
        write!(w, "{},{}", s.contact_point_m[0], s.contact_point_m[1])?;
    } else {
        w.write_all(b",")?;
    }
    w.write_all(b",")?;
    write_bits(w, s.flags, &flag::NAMES)?;
    w.write_all(b",")?;
    write_bits(w, s.events, &event::NAMES)?;
    w.write_all(b"\n")
}

/// Header of the command log written beside the frames.
pub const COMMANDS_HEADER: &str = "tick,t_s,command,refused";

/// The CSV outlet: frames to `path`, the command log to `<path stem>.commands.csv`. Buffers are
/// flushed at least every 100 ms, so a crash loses at most that much.
pub struct CsvOutlet {
    path: PathBuf,
    commands_path: PathBuf,
    rows: BufWriter<File>,
    commands: BufWriter<File>,
    names: Vec<String>,
    dt: f64,
    last_flush: Instant,
}

/// Where the command log of a CSV file goes: `run.csv` → `run.commands.csv`.
pub fn commands_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(|| "frames".into(), |s| s.to_os_string());
    let mut name = stem;
    name.push(".commands.csv");
    path.with_file_name(name)
}

impl CsvOutlet {
    /// Creates both files (and their directory) and writes the headers.
    pub fn create(path: &Path, info: &RunInfo) -> Result<Self, OutletError> {
        let io = |context: String| {
            move |cause| OutletError::Io {
                outlet: "csv".into(),
                context,
                cause,
            }
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(format!("creating {}", dir.display())))?;
        }
        let commands_path = commands_path(path);
        let mut rows = BufWriter::with_capacity(
            1 << 16,
            File::create(path).map_err(io(format!("creating {}", path.display())))?,
        );
        let mut commands = BufWriter::new(
            File::create(&commands_path)
                .map_err(io(format!("creating {}", commands_path.display())))?,
        );
        writeln!(rows, "{HEADER}").map_err(io(format!("writing {}", path.display())))?;
        writeln!(commands, "{COMMANDS_HEADER}")
            .map_err(io(format!("writing {}", commands_path.display())))?;
        Ok(Self {
            path: path.to_path_buf(),
            commands_path,
            rows,
            commands,
            names: info.whiskers.clone(),
            dt: 1.0 / info.physics_rate_hz as f64,
            last_flush: Instant::now(),
        })
    }

    fn io_error(&self, cause: io::Error) -> OutletError {
        OutletError::Io {
            outlet: "csv".into(),
            context: format!(
                "writing {} / {}",
                self.path.display(),
                self.commands_path.display()
            ),
            cause,
        }
    }

    fn flush_if_due(&mut self) -> io::Result<()> {
        if self.last_flush.elapsed() >= Duration::from_millis(100) {
            self.rows.flush()?;
            self.commands.flush()?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    fn write(&mut self, frame: &Frame) -> io::Result<()> {
        let t = frame.tick as f64 * self.dt;
        for (name, s) in self.names.iter().zip(&frame.samples) {
            write_row(&mut self.rows, t, name, s)?;
        }
        for c in &frame.commands {
            writeln!(
                self.commands,
                "{},{},{},{}",
                c.tick,
                c.tick as f64 * self.dt,
                c.command,
                c.refused.map_or("", |r| r.reason())
            )?;
        }
        self.flush_if_due()
    }
}

impl Outlet for CsvOutlet {
    fn name(&self) -> &str {
        "csv"
    }

    fn describe(&self) -> String {
        format!(
            "CSV frames to {} (commands to {})",
            self.path.display(),
            self.commands_path.display()
        )
    }

    fn frame(&mut self, frame: &Frame) -> Result<(), OutletError> {
        self.write(frame).map_err(|e| self.io_error(e))
    }

    fn idle(&mut self) -> Result<(), OutletError> {
        self.flush_if_due().map_err(|e| self.io_error(e))
    }

    fn finish(&mut self) -> Result<(), OutletError> {
        self.rows
            .flush()
            .and_then(|_| self.commands.flush())
            .and_then(|_| self.rows.get_ref().sync_all())
            .and_then(|_| self.commands.get_ref().sync_all())
            .map_err(|e| self.io_error(e))
    }
}
