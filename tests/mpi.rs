//! `vlf build` across MPI ranks (the `mpi` feature): the field built by 1,
//! 2 and 3 loopback ranks has the bytes of the one-process build, and a
//! rank that fails stops the job with a clear message and no file.
//!
//! Run with `cargo test --release --features mpi --test mpi` (needs
//! OpenMPI's `mpirun`; `.ci/run` installs it).
#![cfg(feature = "mpi")]

use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};

const VLF: &str = env!("CARGO_BIN_EXE_vlf");

fn scene() -> String {
    format!("{}/scenes/paper_a_front.xml", env!("CARGO_MANIFEST_DIR"))
}

/// `vlf build` of the demo scene at n = 64, m = 6 into `out`, on `ranks`
/// MPI ranks (None: started alone, without `mpirun`): its exit status and
/// each rank's standard error (mpirun's merged copy can split lines, so
/// each rank's is read from its own file).
fn build(ranks: Option<usize>, out: &Path, extra: &[&str]) -> (ExitStatus, Vec<String>) {
    let logs = tempfile::tempdir().unwrap();
    let mut cmd = match ranks {
        Some(k) => {
            let mut c = Command::new("mpirun");
            c.args([
                "--allow-run-as-root",
                "--oversubscribe",
                "--output-filename",
            ])
            .arg(logs.path())
            .arg("-np")
            .arg(k.to_string())
            .arg(VLF);
            c
        }
        None => Command::new(VLF),
    };
    cmd.arg("build")
        .arg(scene())
        .args(["-n", "64", "-m", "6", "--reproducible", "--threads", "1"])
        .arg("-o")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    if ranks.is_none() {
        let out = cmd.output().expect("run vlf build");
        return (
            out.status,
            vec![String::from_utf8_lossy(&out.stderr).into()],
        );
    }
    cmd.stderr(Stdio::null());
    let status = cmd
        .status()
        .expect("run mpirun (is OpenMPI installed? .ci/run installs it)");
    let stderr = (0..ranks.unwrap_or(1))
        .map(|r| {
            let path = logs.path().join(format!("1/rank.{r}/stderr"));
            std::fs::read_to_string(&path).unwrap_or_else(|e| format!("{}: {e}", path.display()))
        })
        .collect();
    (status, stderr)
}

#[test]
fn ranks_build_the_bytes_of_one_process() {
    same_bytes_on_ranks(&[]);
}

#[test]
fn ranks_push_the_papers_deposits_to_the_bytes_of_one_process() {
    same_bytes_on_ranks(&["--transport", "paper", "--direct", "field"]);
}

/// Builds with `options` alone and on 1, 2 and 3 ranks, and compares.
fn same_bytes_on_ranks(options: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let alone = dir.path().join("alone.vlf");
    let (status, stderr) = build(None, &alone, options);
    assert!(status.success(), "{stderr:?}");
    let expected = std::fs::read(&alone).unwrap();
    for k in [1, 2, 3] {
        let path = dir.path().join(format!("ranks{k}.vlf"));
        let with_stats: Vec<&str> = options.iter().copied().chain(["--stats"]).collect();
        let (status, stderr) = build(Some(k), &path, &with_stats);
        assert!(status.success(), "{k} ranks: {stderr:?}");
        let got = std::fs::read(&path).unwrap();
        assert_eq!(got.len(), expected.len(), "{k} ranks: file size");
        let first = got.iter().zip(&expected).position(|(a, b)| a != b);
        assert_eq!(first, None, "{k} ranks: bytes differ from one process's");
        if k > 1 {
            // Every rank took part and received the others' pieces.
            for (r, text) in stderr.iter().enumerate() {
                let line = text
                    .lines()
                    .find(|l| l.starts_with(&format!("rank {r} of {k}: peak resident")))
                    .unwrap_or_else(|| panic!("{k} ranks: rank {r} did not report: {text}"));
                assert!(!line.contains("received 0 B"), "{line}");
            }
        }
    }
}

#[test]
fn a_failing_rank_stops_the_job_without_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("field.vlf");
    let start = std::time::Instant::now();
    let (status, stderr) = build(Some(2), &path, &[]);
    assert!(!status.success(), "{stderr:?}");
    assert!(
        stderr[0].contains("error: rank 0 of 2:") && stderr[0].contains("stopping every rank"),
        "{stderr:?}"
    );
    assert!(start.elapsed().as_secs() < 60, "the job hung");
    assert!(!path.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "files left"
    );
}
