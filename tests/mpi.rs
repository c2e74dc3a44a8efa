//! `vlf build` across MPI ranks (the `mpi` feature): the field built by 1,
//! 2 and 3 loopback ranks has the bytes of the one-process build, each rank
//! holding only its own subfields where the build allows it, and a rank
//! that fails stops the job with a clear message and no file.
//!
//! Run with `cargo test --release --features mpi --test mpi` (needs
//! OpenMPI's `mpirun`; `.ci/run` installs it).
#![cfg(feature = "mpi")]

use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};

const VLF: &str = env!("CARGO_BIN_EXE_vlf");

/// The demo scene.
const DEMO: &str = "scenes/paper_a_front.xml";

fn scene_path(scene: &str) -> String {
    format!("{}/{scene}", env!("CARGO_MANIFEST_DIR"))
}

/// `vlf build` of the demo scene at n = 64, m = 6 into `out`, on `ranks`
/// MPI ranks (None: started alone, without `mpirun`): its exit status and
/// each rank's standard error (mpirun's merged copy can split lines, so
/// each rank's is read from its own file).
fn build(ranks: Option<usize>, out: &Path, extra: &[&str]) -> (ExitStatus, Vec<String>) {
    build_scene(DEMO, ranks, out, extra)
}

/// [`build`] of `scene` (a path under the repository).
fn build_scene(
    scene: &str,
    ranks: Option<usize>,
    out: &Path,
    extra: &[&str],
) -> (ExitStatus, Vec<String>) {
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
    // n = 64, m = 6 unless `extra` says otherwise.
    let resolution: &[&str] = if extra.contains(&"-n") {
        &[]
    } else {
        &["-n", "64", "-m", "6"]
    };
    cmd.arg("build")
        .arg(scene_path(scene))
        .args(resolution)
        .args(["--reproducible", "--threads", "1"])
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
    // Any number of ranks holds its own run of subfields (5: more than the
    // 4 fixed chunks of directions the gathers once split into).
    same_bytes_on_ranks(DEMO, &[], &[1, 2, 3, 5], Held::Own);
}

#[test]
fn ranks_push_the_papers_deposits_to_the_bytes_of_one_process() {
    same_bytes_on_ranks(
        DEMO,
        &["--transport", "paper", "--direct", "field"],
        &[1, 2, 3],
        Held::Own,
    );
    same_bytes_on_ranks(DEMO, &["--transport", "paper"], &[2], Held::Own);
}

#[test]
fn glass_an_environment_and_textures_on_ranks_have_the_bytes_of_one_process() {
    // Glass (its two sources per slot asked across ranks), thin glass, an
    // environment light and a mirror, textures.
    same_bytes_on_ranks("tests/data/glass/glass_box.xml", &[], &[2, 3], Held::Own);
    same_bytes_on_ranks("tests/data/lights/sky.xml", &[], &[2], Held::Own);
    same_bytes_on_ranks("tests/data/textures/textured_box.xml", &[], &[3], Held::Own);
}

#[test]
fn glossy_lobes_on_ranks_have_the_bytes_of_one_process() {
    // A glossy lobe's samples in other ranks' subfields are asked of their
    // holders once; each cycle the holders send the values they read.
    same_bytes_on_ranks(
        "tests/data/materials/roughconductor_au.xml",
        &[],
        &[1, 2, 3],
        Held::Own,
    );
    // A glossy sphere beside a diffuse one, with point and spot lights.
    same_bytes_on_ranks("tests/data/lights/lamps_box.xml", &[], &[2], Held::Own);
    // Glossy lobes that see an ideal mirror and a rough panel: the specular
    // values their samples read in other ranks' subfields, sent each cycle.
    same_bytes_on_ranks(
        "tests/data/mpi/glossy_mirror_box.xml",
        &[],
        &[2, 3],
        Held::Own,
    );
}

#[test]
fn builds_that_look_up_other_subfields_each_cycle_keep_them_all() {
    // The smooth transport's first bounce read off the field looks up any
    // subfield: every rank holds everything.
    same_bytes_on_ranks(DEMO, &["--direct", "field"], &[2], Held::All);
}

/// What each rank of a build on several holds of the field.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Held {
    /// Its own subfields: together every subfield and T-intersection once.
    Own,
    /// Every subfield.
    All,
}

/// Builds `scene` with `options` alone and on each count of `ranks`, and
/// compares the bytes; checks what each rank held.
fn same_bytes_on_ranks(scene: &str, options: &[&str], ranks: &[usize], held: Held) {
    let dir = tempfile::tempdir().unwrap();
    let alone = dir.path().join("alone.vlf");
    let (status, stderr) = build_scene(scene, None, &alone, options);
    assert!(status.success(), "{stderr:?}");
    let expected = std::fs::read(&alone).unwrap();
    for &k in ranks {
        let path = dir.path().join(format!("ranks{k}.vlf"));
        let with_stats: Vec<&str> = options.iter().copied().chain(["--stats"]).collect();
        let (status, stderr) = build_scene(scene, Some(k), &path, &with_stats);
        assert!(status.success(), "{scene}, {k} ranks: {stderr:?}");
        let got = std::fs::read(&path).unwrap();
        assert_eq!(got.len(), expected.len(), "{scene}, {k} ranks: file size");
        let first = got.iter().zip(&expected).position(|(a, b)| a != b);
        assert_eq!(
            first, None,
            "{scene}, {k} ranks: bytes differ from one process's"
        );
        if k > 1 {
            check_ranks(&stderr, k, held, scene);
        }
    }
}

/// Every rank of `k` took part, received the others' pieces and held what
/// `held` says.
fn check_ranks(stderr: &[String], k: usize, held: Held, scene: &str) {
    let (mut subfields, mut tints) = (0u64, 0u64);
    let mut totals = (0u64, 0u64);
    for (r, text) in stderr.iter().enumerate() {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("rank {r} of {k}: peak resident")))
            .unwrap_or_else(|| panic!("{scene}, {k} ranks: rank {r} did not report: {text}"));
        assert!(!line.contains("received 0 B"), "{line}");
        let numbers = |after: &str| -> (u64, u64) {
            let rest = &line[line.find(after).unwrap_or_else(|| panic!("{line}")) + after.len()..];
            let mut words = rest.split_whitespace();
            let a = words.next().and_then(|w| w.parse().ok());
            let b = words.nth(1).and_then(|w| w.parse().ok());
            (a.expect(line), b.expect(line))
        };
        let (h, d) = numbers("holds ");
        let (t, all) = numbers("subfields, ");
        match held {
            Held::Own => assert!(h > 0 && h < d && t < all, "{scene}, {k} ranks: {line}"),
            Held::All => assert!(h == d && t == all, "{scene}, {k} ranks: {line}"),
        }
        subfields += h;
        tints += t;
        totals = (d, all);
    }
    if held == Held::Own {
        assert_eq!(
            (subfields, tints),
            totals,
            "{scene}, {k} ranks: held once each"
        );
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

/// The bytes a `needs about X` phrase of `text` states.
fn stated_need(text: &str) -> f64 {
    let at = text.find("needs about ").expect(text) + "needs about ".len();
    let mut words = text[at..].split_whitespace();
    let value: f64 = words.next().and_then(|w| w.parse().ok()).expect(text);
    let unit = match words.next().expect(text).trim_end_matches([',', ';']) {
        "B" => 1.0,
        "KiB" => 1024.0,
        "MiB" => 1024.0 * 1024.0,
        "GiB" => 1024.0 * 1024.0 * 1024.0,
        other => panic!("unit {other}: {text}"),
    };
    value * unit
}

#[test]
fn the_memory_check_counts_each_ranks_own_subfields() {
    // A build refused by --max-memory states what it needs: on 2 ranks
    // each needs about half of what grows with the subfields.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("never.vlf");
    let big = ["-n", "400", "-m", "24", "--max-memory", "1M"];
    let (status, alone) = build(None, &path, &big);
    assert!(!status.success(), "{alone:?}");
    let (status, two) = build(Some(2), &path, &big);
    assert!(!status.success(), "{two:?}");
    assert!(two[0].contains("per process"), "{two:?}");
    let (one, each) = (stated_need(&alone[0]), stated_need(&two[0]));
    assert!(
        each < 0.6 * one && each > 0.4 * one,
        "one process {one}, each of 2 {each}: {two:?}"
    );
    assert!(!path.exists());
}
