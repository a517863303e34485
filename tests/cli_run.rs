//! `whisker-emu run` as a user starts it: the embedded default in real time, stopped by
//! SIGTERM or SIGINT — exit status 0, every outlet drained and closed; and `config explain`.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_whisker-emu"))
}

/// Waits until `child` has written `min_bytes` to `file`, sends it `signal`, and returns its exit
/// code and standard error.
fn signal_once_written(
    mut child: std::process::Child,
    file: &std::path::Path,
    min_bytes: u64,
    signal: &str,
) -> (Option<i32>, String) {
    let start = Instant::now();
    while std::fs::metadata(file).map_or(0, |m| m.len()) < min_bytes {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "nothing written to {}",
            file.display()
        );
        assert!(child.try_wait().unwrap().is_none(), "exited early");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (status.code(), err)
}

fn stop_with(signal: &str) {
    let dir = std::env::temp_dir().join(format!("whisker-emu-run-{signal}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let csv = dir.join("frames.csv");
    let child = bin()
        .arg("run")
        .arg("--set")
        .arg("outlets.csv.enabled=true")
        .arg("--set")
        .arg(format!("outlets.csv.path={:?}", csv.display().to_string()))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once frames are being written (and a little longer).
    let (code, err) = signal_once_written(child, &csv, 200_000, signal);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped:"), "{err}");
    assert!(err.contains("csv:") && err.contains("0 dropped"), "{err}");
    // The CSV is complete: the header, then 27 whole rows per frame, ending in a newline.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.ends_with('\n'));
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("t_s,whisker,phase"));
    let rows = lines.len() - 1;
    assert!(rows >= 27 * 10 && rows % 27 == 0, "{rows} rows");
    let cols = lines[0].split(',').count();
    assert!(lines.iter().all(|l| l.split(',').count() == cols));
    let frames_written: usize = err
        .lines()
        .find(|l| l.trim_start().starts_with("csv:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_eq!(frames_written * 27, rows);
    assert!(dir.join("frames.commands.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sigterm_stops_run_cleanly_with_exit_0() {
    stop_with("TERM");
}

#[test]
fn sigint_stops_run_cleanly_with_exit_0() {
    stop_with("INT");
}

/// A stop that cannot finish (here the CSV outlet blocks opening a FIFO nobody reads): a
/// second SIGTERM ends the process at once, exit status 1.
#[test]
fn a_second_signal_ends_a_stop_that_hangs() {
    let dir = std::env::temp_dir().join(format!("whisker-emu-run-fifo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("frames.csv");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let mut child = bin()
        .arg("run")
        .arg("--set")
        .arg("outlets.csv.enabled=true")
        .arg("--set")
        .arg(format!("outlets.csv.path={:?}", fifo.display().to_string()))
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let kill = |child: &std::process::Child| {
        let ok = Command::new("kill")
            .arg("-TERM")
            .arg(child.id().to_string())
            .status()
            .unwrap()
            .success();
        assert!(ok);
    };
    // Once its SIGTERM handler is installed (bit 15 of the caught-signals mask), the first
    // signal only asks.
    let start = Instant::now();
    let status = format!("/proc/{}/status", child.id());
    while !std::fs::read_to_string(&status).is_ok_and(|s| {
        s.lines()
            .find_map(|l| l.strip_prefix("SigCgt:"))
            .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
            .is_some_and(|m| m & (1 << 14) != 0)
    }) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no SIGTERM handler"
        );
        assert!(child.try_wait().unwrap().is_none(), "exited early");
        std::thread::sleep(Duration::from_millis(10));
    }
    kill(&child);
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the first signal waits for the outlet"
    );
    kill(&child);
    let start = Instant::now();
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s.code();
        }
        if start.elapsed() > Duration::from_secs(20) {
            child.kill().ok();
            child.wait().ok();
            panic!("still running 20 s after the second SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(code, Some(1));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_refuses_lockstep_without_a_command_transport() {
    let out = bin()
        .args([
            "run",
            "config/pole.toml",
            "--set",
            "simulation.clock=lockstep",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("lockstep") && err.contains("command transport"),
        "{err}"
    );
}

/// SIGTERM during `simulate` keeps what was written: the CSV is finished, exit 0.
#[test]
fn sigterm_during_simulate_finishes_the_csv() {
    let dir = std::env::temp_dir().join(format!("whisker-emu-sim-term-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("long.csv");
    let child = bin()
        .args([
            "simulate",
            "config/default.toml",
            "--duration",
            "1000",
            "--out",
        ])
        .arg(&csv)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, err) = signal_once_written(child, &csv, 100_000, "TERM");
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped at t ="), "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.ends_with('\n'));
    let lines: Vec<&str> = text.lines().collect();
    let cols = lines[0].split(',').count();
    assert!((lines.len() - 1) % 27 == 0, "{} rows", lines.len() - 1);
    assert!(lines.iter().all(|l| l.split(',').count() == cols));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_says_what_it_publishes_and_finishes_a_set_duration() {
    let out = bin()
        .args(["run", "config/pole.toml", "--duration", "0.05"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("config/pole.toml") && err.contains("1 whiskers"),
        "{err}"
    );
    assert!(err.contains("publishing:"), "{err}");
    assert!(err.contains("done: 1000 ticks, 50 frames"), "{err}");
}

#[test]
fn run_paced_by_spinning_says_so_and_finishes_a_set_duration() {
    let out = bin()
        .args([
            "run",
            "config/pole.toml",
            "--duration",
            "0.05",
            "--set",
            "simulation.clock=\"realtime\"",
            "--set",
            "simulation.realtime_wait=\"spin\"",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("pacing: spinning"), "{err}");
    assert!(err.contains("done: 1000 ticks, 50 frames"), "{err}");
}

#[test]
fn config_explain_documents_every_key() {
    let out = bin().args(["config", "explain"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for key in [
        "simulation.physics_rate_hz",
        "simulation.realtime_wait",
        "array.preset",
        "whiskers[].side",
        "whisking.phase_deg",
        "obstacles[].height_range_mm",
        "outlets.ros2.discovery",
        "record.compression",
    ] {
        assert!(text.contains(key), "{key} missing");
    }
    let out = bin()
        .args(["config", "explain", "obstacles[2]"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("obstacles[].friction") && !text.contains("simulation."));
    let out = bin()
        .args(["config", "explain", "nonsense"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
