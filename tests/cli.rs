//! The command line as a user meets it: help, bad input, clear errors,
//! non-zero exits and no half-written files.

use std::process::Command;

fn vlf(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_vlf"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_command_has_help() {
    for cmd in [
        "build",
        "render",
        "info",
        "demo",
        "compare",
        "reference",
        "view",
        "walk",
    ] {
        let (code, out, _) = vlf(&[cmd, "--help"]);
        assert_eq!(code, 0, "{cmd}");
        assert!(out.contains("Usage"), "{cmd}: {out}");
    }
}

#[test]
fn bad_input_is_reported_and_exits_non_zero() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("f.vlf");
    let out_s = out.to_str().expect("utf8");
    // Missing scene file.
    let (code, _, err) = vlf(&["build", "/nonexistent/scene.xml", "-o", out_s]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/scene.xml"), "{err}");
    // Malformed scene.
    let bad = dir.path().join("bad.xml");
    std::fs::write(&bad, "<scene version=\"3.0.0\"><shape type=\"sphere\"><float name=\"radius\" value=\"-1\"/></shape></scene>")
        .expect("write");
    let (code, _, err) = vlf(&[
        "build",
        bad.to_str().expect("utf8"),
        "-o",
        out_s,
        "-n",
        "20",
        "-m",
        "4",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("bad.xml:1:") && err.contains("radius"),
        "{err}"
    );
    // Impossible parameters.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_a_front.xml");
    for (flag, value) in [
        ("-n", "1"),
        ("-m", "1"),
        ("--threshold", "2"),
        ("--max-cycles", "0"),
        ("--threads", "0"),
    ] {
        let (code, _, err) = vlf(&["build", scene, "-o", out_s, flag, value]);
        assert_ne!(code, 0, "{flag} {value}");
        assert!(err.starts_with("error"), "{flag} {value}: {err}");
    }
    // A build that cannot fit is refused before allocating, with the figure.
    let (code, _, err) = vlf(&["build", scene, "-o", out_s, "-n", "20000", "-m", "256"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("needs about") && err.contains("available"),
        "{err}"
    );
    assert!(!out.exists(), "no output file after a failed build");
    // A damaged field file.
    let junk = dir.path().join("junk.vlf");
    let mut junk_bytes = b"VLFFIELD".to_vec();
    junk_bytes.extend_from_slice(&vlf::fieldfile::VERSION.to_le_bytes());
    junk_bytes.extend_from_slice(b"\x00\x00\x00\x00garbage");
    std::fs::write(&junk, junk_bytes).expect("write");
    let (code, _, err) = vlf(&["info", junk.to_str().expect("utf8")]);
    assert_ne!(code, 0);
    assert!(err.contains("junk.vlf") && err.contains("damaged"), "{err}");
    // Leftover temporary files: none.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn build_render_info_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let field = dir.path().join("f.vlf");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_a_front.xml");
    let (code, _, err) = vlf(&[
        "build",
        scene,
        "-o",
        field.to_str().expect("utf8"),
        "-n",
        "40",
        "-m",
        "5",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("cycle  0") && err.contains("absorbed"),
        "{err}"
    );
    let (code, out, err) = vlf(&["info", field.to_str().expect("utf8")]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("n = 40, m = 5") && out.contains("view0"),
        "{out}"
    );
    // A reader that stops early (`vlf info f.vlf | head`) ends it quietly.
    let mut child = Command::new(env!("CARGO_BIN_EXE_vlf"))
        .args(["info", field.to_str().expect("utf8")])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs");
    drop(child.stdout.take());
    let done = child.wait_with_output().expect("waits");
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for (mode, ext) in [("interpolated", "exr"), ("nearest", "png"), ("lens", "png")] {
        let img = dir.path().join(format!("{mode}.{ext}"));
        let (code, _, err) = vlf(&[
            "render",
            field.to_str().expect("utf8"),
            "-o",
            img.to_str().expect("utf8"),
            "--reconstruction",
            mode,
            "--width",
            "64",
            "--height",
            "48",
        ]);
        assert_eq!(code, 0, "{err}");
        let loaded = vlf::image::Image::load(&img).expect("image");
        assert_eq!((loaded.width, loaded.height), (64, 48));
    }
    let (code, _, err) = vlf(&[
        "render",
        field.to_str().expect("utf8"),
        "-o",
        "x.png",
        "--view",
        "nope",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("no view 'nope'"), "{err}");
}
