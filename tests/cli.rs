//! The command line as a user meets it: help, bad input, clear errors,
//! non-zero exits and no half-written files; what a Mitsuba scene sets for
//! the whole render through it (`-D name=value` parameters for `vlf build`
//! and `vlf reference`, the integrator's `max_depth` as the build's bounce
//! limit).

use glam::Vec3;
use std::path::Path;
use std::process::Command;
use vlf::image::Image;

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
    // An output path that cannot be written is refused before the build
    // (the progress of a build never starts), saying it once.
    let nowhere = dir.path().join("no-such-folder/f.vlf");
    let (code, _, err) = vlf(&["build", scene, "-o", nowhere.to_str().expect("utf8")]);
    assert_ne!(code, 0);
    assert!(
        err.contains("cannot write the field to") && err.contains("no-such-folder"),
        "{err}"
    );
    assert!(!err.contains("cycle"), "the build ran first: {err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let (code, _, err) = vlf(&["build", scene, "-o", dir.path().to_str().expect("utf8")]);
    assert_ne!(code, 0);
    assert!(err.contains("is a folder"), "{err}");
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

// ------------------------------------------- scene parameters and max_depth

/// An open box (the paper's, without its mirror and spheres) lit by a small
/// rectangle just under the ceiling that emits downwards: the ceiling gets
/// no direct light at all. The integrator's depth is `$depth`, the light's
/// radiance `$power` (default 12).
const BOX: &str = r#"<scene version="3.0.0">
<default name="power" value="12"/>
<integrator type="path"><integer name="max_depth" value="$depth"/></integrator>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.12,0.45,0.15"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><scale value="0.25"/><rotate x="1" angle="90"/><translate value="0, 0.9, -0.3"/></transform>
  <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf><emitter type="area"><rgb name="radiance" value="$power"/></emitter></shape>
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0,3.4" target="0,0,-0.2" up="0,1,0"/></transform>
  <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/><rfilter type="box"/></film></sensor>
</scene>
"#;

/// Builds the box with `defines` and renders its view; returns the image and the build's stderr.
fn build_and_render(dir: &Path, tag: &str, defines: &[&str]) -> (Image, String) {
    let scene = dir.join("box.xml");
    std::fs::write(&scene, BOX).unwrap();
    let field = dir.join(format!("{tag}.vlf"));
    let image = dir.join(format!("{tag}.exr"));
    let mut args = vec![
        "build",
        scene.to_str().unwrap(),
        "-o",
        field.to_str().unwrap(),
        "-n",
        "48",
        "-m",
        "6",
    ];
    for d in defines {
        args.extend(["-D", d]);
    }
    let (code, _, err) = vlf(&args);
    assert_eq!(code, 0, "{err}");
    // One ray per pixel: an edge pixel averaged over several would mix
    // the emitter with what lies beside it.
    let (code, _, rerr) = vlf(&[
        "render",
        field.to_str().unwrap(),
        "-o",
        image.to_str().unwrap(),
        "--edge-samples",
        "0",
    ]);
    assert_eq!(code, 0, "{rerr}");
    (Image::load(&image).unwrap(), err)
}

/// Mean of the pixels in rows `rows` and the middle half of the columns.
fn band(img: &Image, rows: std::ops::Range<u32>) -> Vec3 {
    let (x0, x1) = (img.width / 4, 3 * img.width / 4);
    let mut sum = Vec3::ZERO;
    let mut n = 0.0;
    for y in rows {
        for x in x0..x1 {
            sum += img.get(x, y);
            n += 1.0;
        }
    }
    sum / n
}

#[test]
fn max_depth_limits_the_bounces() {
    let dir = tempfile::tempdir().unwrap();
    let (all, _) = build_and_render(dir.path(), "all", &["depth=-1"]);
    let (direct, log2) = build_and_render(dir.path(), "direct", &["depth=2"]);
    let (emitters, log1) = build_and_render(dir.path(), "emitters", &["depth=1"]);
    assert!(
        log2.contains("max_depth = 2") && log2.contains("direct light"),
        "{log2}"
    );
    assert!(log1.contains("max_depth = 1"), "{log1}");
    // `vlf render` without a size renders the film's.
    assert_eq!((all.width, all.height), (64, 64));

    // The ceiling near the open front (the image's top rows) sees the light
    // only after a bounce off the floor or the walls.
    let ceiling = |img: &Image| band(img, 0..3);
    assert!(ceiling(&all).min_element() > 0.01, "{}", ceiling(&all));
    assert_eq!(ceiling(&direct), Vec3::ZERO);
    // The floor (bottom rows) is lit directly: the same light at depth 2,
    // and more with the bounces.
    let floor = |img: &Image| band(img, 60..64);
    assert!(floor(&direct).min_element() > 0.05, "{}", floor(&direct));
    assert!((floor(&all) - floor(&direct)).min_element() > 0.0);

    // Depth 1: only the emitter, with exactly the radiance it has in every
    // other image; everything else is black.
    let mut lit = 0;
    for (i, p) in emitters.pixels.iter().enumerate() {
        if *p == Vec3::ZERO {
            continue;
        }
        lit += 1;
        assert!(
            (*p - Vec3::splat(12.0)).abs().max_element() < 1e-3,
            "pixel {i} is {p} at depth 1"
        );
        assert_eq!(*p, all.pixels[i], "pixel {i}");
    }
    assert!(lit > 10, "the emitter is seen ({lit} pixels)");
    assert_eq!(floor(&emitters), Vec3::ZERO);
}

#[test]
fn defines_set_parameters_as_mitsuba_does() {
    let dir = tempfile::tempdir().unwrap();
    // -D overrides a <default>, and sets a parameter that has none ($depth).
    let (bright, _) = build_and_render(dir.path(), "bright", &["depth=2", "power=24"]);
    let (normal, _) = build_and_render(dir.path(), "normal", &["depth=2"]);
    let floor = |img: &Image| band(img, 60..64);
    let ratio = floor(&bright) / floor(&normal);
    assert!(
        (ratio - Vec3::splat(2.0)).abs().max_element() < 1e-3,
        "{ratio}"
    );

    let scene = dir.path().join("box.xml");
    let scene = scene.to_str().unwrap();
    let out = dir.path().join("x.vlf");
    let out = out.to_str().unwrap();
    let small = ["-n", "24", "-m", "4"];
    // Without -D depth, the scene's $depth is undefined: the error says where and how.
    let (code, _, err) = vlf(&[&["build", scene, "-o", out][..], &small].concat());
    assert_ne!(code, 0);
    assert!(
        err.contains("box.xml:3:") && err.contains("$depth") && err.contains("-D depth="),
        "{err}"
    );
    // A parameter the scene never uses is refused, as Mitsuba refuses it.
    let (code, _, err) = vlf(&[
        &["build", scene, "-o", out, "-D", "depth=2", "-D", "colour=3"][..],
        &small,
    ]
    .concat());
    assert_ne!(code, 0);
    assert!(err.contains("-D colour=3 is not used"), "{err}");
    // Bad syntax.
    for bad in ["depth", "=2", "de pth=2"] {
        let (code, _, err) = vlf(&["build", scene, "-o", out, "-D", bad]);
        assert_ne!(code, 0, "{bad}");
        assert!(
            err.contains("--define <NAME=VALUE>")
                && (err.contains("expected NAME=VALUE") || err.contains("not a parameter name")),
            "{bad}: {err}"
        );
    }
    assert!(!Path::new(out).exists(), "no field from a refused build");
    // `vlf reference` takes -D too, and says it does not honour max_depth.
    let png = dir.path().join("ref.png");
    let (code, _, err) = vlf(&[
        "reference",
        scene,
        "-D",
        "depth=2",
        "--spp",
        "1",
        "--width",
        "8",
        "--height",
        "8",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("max_depth = 2 is not honoured"), "{err}");
    let (code, _, err) = vlf(&[
        "reference",
        scene,
        "--spp",
        "1",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("$depth"), "{err}");
}
