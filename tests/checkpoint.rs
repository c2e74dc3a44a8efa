//! Builds that are killed, interrupted or refused: `--checkpoint` and
//! `--resume` end with the same bytes as a build that ran through, whatever
//! the point a real SIGKILL stopped it at; SIGINT and SIGTERM stop a build
//! within a second with the last checkpoint kept and no partial output;
//! `--max-memory` refuses a build before it starts, and the estimate it
//! checks lies within 10% of the measured peak on every shared scene.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_a_front.xml");
/// Small enough for a test, large enough that every phase takes a while.
const SETTINGS: [&str; 5] = ["-n", "100", "-m", "8", "--reproducible"];

fn build_command(output: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vlf"));
    c.arg("build")
        .arg(SCENE)
        .arg("-o")
        .arg(output)
        .args(SETTINGS)
        .args(extra);
    c
}

fn run_to_end(output: &Path, extra: &[&str]) -> String {
    let out = build_command(output, extra).output().expect("vlf runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "vlf build {extra:?} failed: {err}");
    err
}

/// Starts a build and returns once its stderr shows a line starting with
/// `trigger` (then `delay` later), with the child still running.
fn start_until(
    output: &Path,
    extra: &[&str],
    trigger: &str,
    delay: Duration,
) -> std::process::Child {
    let mut child = build_command(output, extra)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("vlf starts");
    let stderr = child.stderr.take().expect("piped");
    let mut lines = BufReader::new(stderr).lines();
    let mut seen = Vec::new();
    loop {
        match lines.next() {
            Some(Ok(line)) => {
                let hit = line.starts_with(trigger);
                seen.push(line);
                if hit {
                    break;
                }
            }
            _ => panic!("the build ended before '{trigger}': {seen:#?}"),
        }
    }
    // Keep draining stderr so the child never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    std::thread::sleep(delay);
    child
}

fn temporary_files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.to_string_lossy().ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn killed_builds_resume_to_the_same_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let reference = dir.path().join("reference.vlf");
    run_to_end(&reference, &[]);
    let reference = std::fs::read(&reference).expect("reference field");
    // Where a real SIGKILL lands: rasterising, as cycle 0's state is being
    // saved (or just before or after), in cycle 1, in cycle 3, and while the
    // finished field is being saved.
    // The kills are timed by the build's own progress lines, so they land
    // in the named phase on a slow or a fast machine alike; what each
    // resume finds (nothing, the geometry, or the geometry and some cycles)
    // is checked as far as the timing allows.
    for (point, trigger, delay_ms, resumed_from) in [
        ("rasterise", "field:", 0, "no checkpoint of this build yet"),
        (
            "saving cycle 0",
            "cycle  0:",
            0,
            "resuming after rasterisation",
        ),
        ("cycle 1", "cycle  0:", 60, "resuming after rasterisation"),
        (
            "cycle 3",
            "cycle  2:",
            20,
            "resuming after rasterisation and",
        ),
        ("saving", "built in", 0, "resuming after rasterisation and"),
    ] {
        let out_dir = dir.path().join(point.replace(' ', "_"));
        std::fs::create_dir_all(&out_dir).expect("mkdir");
        let output = out_dir.join("field.vlf");
        let checkpoint = out_dir.join("checkpoint");
        let ck = checkpoint.to_str().expect("utf8");
        let mut child = start_until(
            &output,
            &["--checkpoint", ck],
            trigger,
            Duration::from_millis(delay_ms),
        );
        child.kill().expect("SIGKILL");
        child.wait().expect("reaped");
        if let Ok(partial) = std::fs::read(&output) {
            // Killed after the rename: the field is whole.
            assert!(
                partial == reference,
                "{point}: a partial field at the output path"
            );
        }
        let err = run_to_end(&output, &["--resume", ck]);
        assert!(err.contains(resumed_from), "{point}: {err}");
        let resumed = std::fs::read(&output).expect("resumed field");
        assert!(
            resumed == reference,
            "{point}: the resumed field differs from an uninterrupted build ({err})"
        );
        assert!(
            !checkpoint.exists(),
            "{point}: checkpoint left after success"
        );
        // A kill leaves at most its own temporary file, never at the output path.
        for tmp in temporary_files(&out_dir) {
            std::fs::remove_file(tmp).expect("remove");
        }
    }
}

#[test]
fn sigint_and_sigterm_stop_at_once_and_keep_the_checkpoint() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (signal, status) in [("INT", 130), ("TERM", 143)] {
        let output = dir.path().join(format!("{signal}.vlf"));
        let checkpoint = dir.path().join(format!("{signal}-checkpoint"));
        let ck = checkpoint.to_str().expect("utf8");
        let mut child = start_until(&output, &["--checkpoint", ck], "cycle  1:", Duration::ZERO);
        let sent = Instant::now();
        let kill = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .expect("kill runs");
        assert!(kill.success());
        let code = child.wait().expect("reaped").code();
        let took = sent.elapsed();
        assert_eq!(code, Some(status), "SIG{signal}: exit status");
        assert!(
            took < Duration::from_secs(1),
            "SIG{signal}: stopped after {took:?}"
        );
        assert!(!output.exists(), "SIG{signal}: a field at the output path");
        assert!(
            checkpoint.join("geometry.vlf").exists() && checkpoint.join("state.vlfstate").exists(),
            "SIG{signal}: the last checkpoint is gone"
        );
        for d in [dir.path(), checkpoint.as_path()] {
            assert!(
                temporary_files(d).is_empty(),
                "SIG{signal}: temporary files left: {:?}",
                temporary_files(d)
            );
        }
    }
    // The interrupted build resumes to an uninterrupted build's bytes.
    let reference = dir.path().join("reference.vlf");
    run_to_end(&reference, &[]);
    let output = dir.path().join("INT.vlf");
    let ck = dir.path().join("INT-checkpoint");
    let err = run_to_end(&output, &["--resume", ck.to_str().expect("utf8")]);
    assert!(err.contains("resuming after rasterisation and"), "{err}");
    assert!(
        std::fs::read(&output).expect("resumed") == std::fs::read(&reference).expect("reference"),
        "the field resumed after SIGINT differs from an uninterrupted build"
    );
}

#[test]
fn a_checkpoint_of_another_build_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("f.vlf");
    let ck = dir.path().join("ck");
    let ck_s = ck.to_str().expect("utf8");
    let mut child = start_until(
        &output,
        &["--checkpoint", ck_s],
        "cycle  0:",
        Duration::ZERO,
    );
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let out = Command::new(env!("CARGO_BIN_EXE_vlf"))
        .args(["build", SCENE, "-o"])
        .arg(&output)
        .args(["-n", "90", "-m", "8", "--resume", ck_s])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("a checkpoint of another build"), "{err}");
    assert!(!output.exists());
    // A damaged state file is named as such.
    let state = ck.join("state.vlfstate");
    let mut bytes = std::fs::read(&state).expect("state");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    std::fs::write(&state, bytes).expect("write");
    let out = build_command(&output, &["--resume", ck_s])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("state.vlfstate: damaged checkpoint: checksum mismatch"),
        "{err}"
    );
}

#[test]
fn max_memory_refuses_a_build_before_it_starts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("f.vlf");
    let start = Instant::now();
    let out = build_command(&output, &["--max-memory", "16M"])
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("more than --max-memory 16.0 MiB"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(5), "it built first");
    assert!(!output.exists());
    let out = build_command(&output, &["--max-memory", "lots"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2), "clap's usage error");
    assert!(String::from_utf8_lossy(&out.stderr).contains("'lots' is not a size"));
}

/// A size as `vlf` prints it ("123.4 MiB") in bytes.
fn printed_bytes(text: &str, after: &str) -> f64 {
    let at = text
        .find(after)
        .unwrap_or_else(|| panic!("no '{after}' in {text}"))
        + after.len();
    let mut words = text[at..].split_whitespace();
    let value: f64 = words.next().and_then(|v| v.parse().ok()).expect("a number");
    let unit = match words.next() {
        Some("KiB") => 1024.0,
        Some("MiB") => 1024.0 * 1024.0,
        Some("GiB") => 1024.0 * 1024.0 * 1024.0,
        other => panic!("unit {other:?} in {text}"),
    };
    value * unit
}

#[test]
fn the_memory_estimate_is_within_ten_percent_of_the_peak() {
    let scenes = common::shared("scenes");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut checked = 0;
    for entry in std::fs::read_dir(&scenes).expect("scenes") {
        let scene = entry.expect("entry").path();
        if scene.extension().and_then(|e| e.to_str()) != Some("xml") {
            continue;
        }
        let out = Command::new(env!("CARGO_BIN_EXE_vlf"))
            .arg("build")
            .arg(&scene)
            .arg("-o")
            .arg(dir.path().join("f.vlf"))
            .args(["-n", "120", "-m", "10", "--stats"])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{}: {err}", scene.display());
        let estimate = printed_bytes(&err, "needs about ");
        let peak = printed_bytes(&err, "peak resident with saving ");
        let ratio = estimate / peak;
        eprintln!("{}: estimate / peak {ratio:.3}", scene.display());
        assert!(
            (ratio - 1.0).abs() <= 0.10,
            "{}: estimate {estimate} against a peak of {peak} bytes",
            scene.display()
        );
        checked += 1;
    }
    assert!(
        checked >= 6,
        "only {checked} scenes in {}",
        scenes.display()
    );
}
