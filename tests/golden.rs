//! Field bytes and images pinned (issue 17, point 4): a change that should
//! change no behaviour (a refactor, a speed-up) must leave the field file's
//! bytes and the default render of the demo, `meshes_lens` and
//! `paper_a_inside` exactly as they were. A deliberate change (the format,
//! the transport, the eye) re-pins them:
//!
//!     VLF_BLESS=1 cargo test --release --test golden
//!
//! and commits `tests/data/golden.txt`, saying why in the commit. The pins
//! hold for the platform they were made on (architecture, system and C
//! library, whose `sin` and `exp` the build calls); elsewhere the test says
//! so and checks nothing.

use std::fmt::Write as _;
use vlf::build::build_field_quietly;
use vlf::field::FieldParams;
use vlf::propagate::PropagationParams;
use vlf::render::RenderSettings;
use vlf::scene::Scene;

mod common;

/// Where the pins are kept.
const PINS: &str = "tests/data/golden.txt";

/// 64-bit FNV-1a of `bytes` (stable across Rust versions, unlike the
/// standard library's hasher).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The platform the pins are valid on.
fn platform() -> String {
    let libc = std::process::Command::new("ldd")
        .arg("--version")
        .output()
        .ok()
        .and_then(|out| {
            String::from_utf8_lossy(&out.stdout)
                .lines()
                .next()
                .map(str::to_string)
        })
        .unwrap_or_else(|| "unknown C library".into());
    format!(
        "{}-{} {}",
        std::env::consts::ARCH,
        std::env::consts::OS,
        libc
    )
}

/// The scenes pinned: the demo and two shared scenes (a thin lens with
/// meshes; the paper's box seen from inside), at a small n and m.
fn scenes() -> Vec<(&'static str, Scene)> {
    let shared = |name: &str| {
        let path = common::shared(&format!("scenes/{name}.xml"));
        vlf::mitsuba::load_file(&path, &vlf::mitsuba::LoadOptions::default())
            .unwrap_or_else(|e| panic!("{e}"))
            .scene
    };
    vec![
        ("demo", vlf::mitsuba::demo_scene()),
        ("meshes_lens", shared("meshes_lens")),
        ("paper_a_inside", shared("paper_a_inside")),
    ]
}

/// Per scene, the hash of its field file's bytes and of its default render
/// (96 x 96, the scene's first view), as the pin file's lines.
fn pins() -> String {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut lines = format!("platform {}\n", platform());
    for (name, scene) in scenes() {
        let mut field = build_field_quietly(
            &scene,
            "golden",
            FieldParams { n: 48, m: 5 },
            &PropagationParams::default(),
        );
        field.build.clear_timings();
        let path = dir.path().join(format!("{name}.vlf"));
        field.save(&path).expect("save");
        let bytes = std::fs::read(&path).expect("read back");
        let mut view = field.views[0].clone();
        (view.width, view.height) = (96, 96);
        let image = vlf::render::render(&field, &view, &RenderSettings::default());
        let pixels: Vec<u8> = image
            .pixels
            .iter()
            .flat_map(|p| p.to_array())
            .flat_map(f32::to_le_bytes)
            .collect();
        writeln!(
            lines,
            "{name} field {:016x} image {:016x}",
            fnv1a(&bytes),
            fnv1a(&pixels)
        )
        .expect("a string takes writes");
    }
    lines
}

#[test]
fn field_bytes_and_images_are_as_pinned() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(PINS);
    let now = pins();
    if std::env::var_os("VLF_BLESS").is_some() {
        std::fs::write(&path, &now).expect("writing the pins");
        eprintln!("pinned:\n{now}");
        return;
    }
    let pinned = std::fs::read_to_string(&path).expect("tests/data/golden.txt");
    let (pinned_platform, now_platform) = (pinned.lines().next(), now.lines().next());
    if pinned_platform != now_platform {
        eprintln!(
            "golden: pinned on '{}', this is '{}': nothing compared",
            pinned_platform.unwrap_or(""),
            now_platform.unwrap_or("")
        );
        return;
    }
    for (want, got) in pinned.lines().zip(now.lines()).skip(1) {
        assert_eq!(
            got, want,
            "a field's bytes or its render changed; if that is deliberate (a format, \
             transport or eye change), re-pin with VLF_BLESS=1 cargo test --release \
             --test golden and say why in the commit"
        );
    }
    assert_eq!(
        pinned.lines().count(),
        now.lines().count(),
        "{PINS} lists other scenes"
    );
}

#[test]
fn the_hash_is_fnv1a() {
    // Published FNV-1a 64 test vectors.
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
}
