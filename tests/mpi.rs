//! `vlf build` across MPI ranks (the `mpi` feature): the field built by 1,
//! 2 and 3 loopback ranks has the bytes of the one-process build, and a
//! rank that fails stops the job with a clear message and no file.
//!
//! Run with `cargo test --release --features mpi --test mpi` (needs
//! OpenMPI's `mpirun`; `.ci/run` installs it).
#![cfg(feature = "mpi")]

use std::path::Path;
use std::process::Command;

const VLF: &str = env!("CARGO_BIN_EXE_vlf");

fn scene() -> String {
    format!("{}/scenes/paper_a_front.xml", env!("CARGO_MANIFEST_DIR"))
}

/// `vlf build` of the demo scene at n = 64, m = 6 into `out`, on `ranks`
/// MPI ranks (None: started alone, without `mpirun`).
fn build(ranks: Option<usize>, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut cmd = match ranks {
        Some(k) => {
            let mut c = Command::new("mpirun");
            c.args(["--allow-run-as-root", "--oversubscribe", "-np"])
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
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1");
    cmd.output()
        .expect("run vlf build (is OpenMPI's mpirun installed?)")
}

#[test]
fn ranks_build_the_bytes_of_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let alone = dir.path().join("alone.vlf");
    let out = build(None, &alone, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let expected = std::fs::read(&alone).unwrap();
    for k in [1, 2, 3] {
        let path = dir.path().join(format!("ranks{k}.vlf"));
        let out = build(Some(k), &path, &["--stats"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{k} ranks: {stderr}");
        let got = std::fs::read(&path).unwrap();
        assert_eq!(got.len(), expected.len(), "{k} ranks: file size");
        let first = got.iter().zip(&expected).position(|(a, b)| a != b);
        assert_eq!(first, None, "{k} ranks: bytes differ from one process's");
        if k > 1 {
            // Every rank took part: each reports what it received.
            for r in 0..k {
                assert!(
                    stderr.contains(&format!("rank {r} of {k}: peak resident")),
                    "{k} ranks: rank {r} did not report: {stderr}"
                );
            }
        }
    }
}

#[test]
fn a_failing_rank_stops_the_job_without_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("field.vlf");
    let start = std::time::Instant::now();
    let out = build(Some(2), &path, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("error: rank 0 of 2:") && stderr.contains("stopping every rank"),
        "{stderr}"
    );
    assert!(start.elapsed().as_secs() < 60, "the job hung");
    assert!(!path.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "files left"
    );
}
