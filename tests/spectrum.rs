//! Spectra in Mitsuba scenes against Mitsuba 3's own sRGB for them.
//!
//! `tests/data/spectrum/reference.tsv` is written by
//! `scripts/spectrum_reference.py` with Mitsuba's Python API (3.9.1): the
//! `reflectance` of a `diffuse` BSDF and the `radiance` of an `area`
//! emitter as `scalar_rgb` reads them, black bodies as `scalar_spectral`
//! integrates them, and colour-science's independent integration of the
//! sampled cases. Every case is loaded by vlf from the same XML fragment.

use glam::Vec3;
use std::path::Path;
use vlf::mitsuba::{load_str, LoadOptions, LoadedScene};

/// One row of the reference file.
struct Case {
    source: String,
    name: String,
    kind: String,
    fragment: String,
    rgb: Vec3,
}

fn cases() -> Vec<Case> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spectrum/reference.tsv");
    let text = std::fs::read_to_string(&path).expect("the reference file is in the repository");
    let mut out = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split('\t').collect();
        if f[0] != "mitsuba" && f[0] != "colour" {
            continue;
        }
        let v: Vec<f32> = f[4].split(' ').map(|x| x.parse().unwrap()).collect();
        out.push(Case {
            source: f[0].into(),
            name: f[1].into(),
            kind: f[2].into(),
            fragment: f[3].into(),
            rgb: Vec3::from_slice(&v),
        });
    }
    assert!(out.len() >= 10, "the reference file has its cases");
    out
}

fn load(xml: &str) -> LoadedScene {
    load_str(xml, "test.xml", Path::new("."), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}\n{xml}"))
}

/// The colour vlf gives a case's fragment (a sphere's reflectance or radiance).
fn vlf_colour(case: &Case) -> Vec3 {
    let body = match case.kind.as_str() {
        "reflectance" => format!("<bsdf type=\"diffuse\">{}</bsdf>", case.fragment),
        "emission" => format!("<emitter type=\"area\">{}</emitter>", case.fragment),
        other => panic!("unknown kind {other}"),
    };
    let xml = format!("<scene version=\"3.0.0\"><shape type=\"sphere\">{body}</shape></scene>");
    let m = load(&xml).scene.objects[0].material;
    if case.kind == "reflectance" {
        m.kd
    } else {
        m.emission
    }
}

/// `|vlf - reference| <= rel * |reference| + abs` in every channel.
fn within(a: Vec3, b: Vec3, rel: f32, abs: f32) -> bool {
    (a - b).abs().cmple(b.abs() * rel + Vec3::splat(abs)).all()
}

/// Compares vlf with every case from `source` within `rel` (relative) and
/// `abs`; prints and returns how many were checked.
fn compare_with(source: &str, rel: f32, abs: f32) -> usize {
    let mut checked = 0;
    let mut worst = 0.0f32;
    for case in cases().iter().filter(|c| c.source == source) {
        let got = vlf_colour(case);
        let relative = (got - case.rgb).abs() / case.rgb.abs().max(Vec3::splat(abs / rel));
        worst = worst.max(relative.max_element());
        assert!(
            within(got, case.rgb, rel, abs),
            "{}: vlf {got} vs {source} {}",
            case.name,
            case.rgb
        );
        checked += 1;
    }
    println!("largest relative difference from {source}: {worst:e}");
    checked
}

#[test]
fn spectra_match_mitsuba_scalar_rgb() {
    // vlf integrates in f64 like Mitsuba's scalar_rgb (which returns f32):
    // measured within 2e-6 relative; 1e-4 leaves room and still fails on
    // any change to the rule (1001 integration points instead of 1000 fail).
    assert_eq!(compare_with("mitsuba", 1e-4, 1e-6), 10);
}

#[test]
fn spectra_agree_with_colour_science() {
    // colour-science integrates at 1 nm as a sum over 471 wavelengths;
    // Mitsuba's 1000-point sum is 0.1% low for a flat spectrum: 0.5%.
    assert!(compare_with("colour", 5e-3, 1e-4) >= 5);
}

#[test]
fn spectrum_plugins_and_files_equal_their_sampled_forms() {
    let refl = |inner: &str| {
        load(&format!(
            "<scene version=\"3.0.0\"><shape type=\"sphere\"><bsdf type=\"diffuse\">{inner}</bsdf></shape></scene>"
        ))
        .scene
        .objects[0]
            .material
            .kd
    };
    let sampled =
        refl("<spectrum name=\"reflectance\" value=\"400:0.2, 500:0.4, 600:0.8, 700:0.6\"/>");
    let regular = refl(
        "<spectrum type=\"regular\" name=\"reflectance\"><float name=\"wavelength_min\" value=\"400\"/>\
         <float name=\"wavelength_max\" value=\"700\"/><string name=\"values\" value=\"0.2, 0.4, 0.8, 0.6\"/></spectrum>",
    );
    let irregular = refl(
        "<spectrum type=\"irregular\" name=\"reflectance\"><string name=\"wavelengths\" value=\"400, 500, 600, 700\"/>\
         <string name=\"values\" value=\"0.2 0.4 0.8 0.6\"/></spectrum>",
    );
    assert_eq!(sampled, regular);
    assert_eq!(sampled, irregular);
    let dir = std::env::temp_dir().join(format!("vlf-spd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("s.spd"),
        "# a comment\n400 0.2\n500 0.4\n600 0.8\n700 0.6\n",
    )
    .unwrap();
    let xml = "<scene version=\"3.0.0\"><shape type=\"sphere\"><bsdf type=\"diffuse\">\
               <spectrum name=\"reflectance\" filename=\"s.spd\"/></bsdf></shape></scene>";
    let from_file = load_str(xml, "test.xml", &dir, &LoadOptions::default())
        .unwrap()
        .scene
        .objects[0]
        .material
        .kd;
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(sampled, from_file);
    // The RGB plugins are RGB whatever the parameter.
    let uniform = refl("<spectrum type=\"uniform\" name=\"reflectance\"><float name=\"value\" value=\"0.3\"/></spectrum>");
    assert_eq!(uniform, Vec3::splat(0.3));
    let srgb = refl("<texture type=\"srgb\" name=\"reflectance\"><rgb name=\"color\" value=\"0.1, 0.2, 0.3\"/></texture>");
    assert_eq!(srgb, Vec3::new(0.1, 0.2, 0.3));
    let d65 = refl(
        "<spectrum type=\"d65\" name=\"reflectance\"><rgb name=\"color\" value=\"0.2, 0.4, 0.1\"/>\
         <float name=\"scale\" value=\"2\"/></spectrum>",
    );
    assert_eq!(d65, Vec3::new(0.4, 0.8, 0.2));
    let raw = refl("<spectrum type=\"rawconstant\" name=\"reflectance\"><float name=\"value\" value=\"0.7\"/></spectrum>");
    assert_eq!(raw, Vec3::splat(0.7));
    // A named black body, referred to from an emitter.
    let xml = "<scene version=\"3.0.0\"><spectrum type=\"blackbody\" id=\"bb\"><float name=\"temperature\" value=\"2700\"/></spectrum>\
               <shape type=\"sphere\"><emitter type=\"area\"><ref name=\"radiance\" id=\"bb\"/></emitter></shape></scene>";
    let e = load(xml).scene.objects[0].material.emission;
    let direct = cases()
        .into_iter()
        .find(|c| c.name == "blackbody_2700")
        .unwrap();
    assert!(within(e, direct.rgb, 1e-4, 1e-6), "{e} vs {}", direct.rgb);
}

#[test]
fn out_of_gamut_reflectance_is_clamped_with_a_warning() {
    let case = cases()
        .into_iter()
        .find(|c| c.name == "sampled_out_of_gamut" && c.source == "mitsuba")
        .unwrap();
    let xml = format!(
        "<scene version=\"3.0.0\"><shape type=\"sphere\"><bsdf type=\"diffuse\">{}</bsdf></shape></scene>",
        case.fragment
    );
    let l = load(&xml);
    assert!(
        l.warnings
            .iter()
            .any(|w| w.starts_with("test.xml:1:") && w.contains("gamut") && w.contains("clamped")),
        "{:?}",
        l.warnings
    );
}

#[test]
fn bad_spectra_are_refused_with_their_place() {
    let reflectance = |value: &str| format!("<spectrum name=\"reflectance\" value=\"{value}\"/>");
    let cases = [
        ("bsdf type=\"diffuse\"", reflectance("500:0.1, 400:0.2"), "must increase"),
        ("bsdf type=\"diffuse\"", reflectance("500:0.1"), "at least two"),
        ("bsdf type=\"diffuse\"", reflectance("400:0.1, 500:-0.2"), "negative"),
        ("bsdf type=\"diffuse\"", reflectance("400:0.1, 500:x"), "wavelength:value pair"),
        ("bsdf type=\"diffuse\"", reflectance("grey"), "neither a number"),
        ("emitter type=\"area\"", "<spectrum type=\"blackbody\" name=\"radiance\"/>".into(), "temperature"),
        ("emitter type=\"area\"", "<spectrum type=\"blackbody\" name=\"radiance\"><float name=\"temperature\" value=\"-3\"/></spectrum>".into(), "positive"),
        ("emitter type=\"area\"", "<spectrum type=\"regular\" name=\"radiance\"><float name=\"wavelength_min\" value=\"400\"/><float name=\"wavelength_max\" value=\"700\"/><string name=\"values\" value=\"1\"/></spectrum>".into(), "at least two"),
        ("emitter type=\"area\"", "<spectrum type=\"irregular\" name=\"radiance\"><string name=\"wavelengths\" value=\"400 500\"/><string name=\"values\" value=\"1\"/></spectrum>".into(), "2 wavelengths but 1"),
        ("emitter type=\"area\"", "<spectrum type=\"rainbow\" name=\"radiance\"/>".into(), "rainbow"),
        ("emitter type=\"area\"", "<spectrum type=\"regular\" name=\"radiance\"><float name=\"wavelength_min\" value=\"400\"/><string name=\"values\" value=\"1 2\"/></spectrum>".into(), "wavelength_max"),
        ("emitter type=\"area\"", "<spectrum type=\"srgb\" name=\"radiance\"/>".into(), "needs a 'color'"),
        ("emitter type=\"area\"", "<spectrum name=\"radiance\" filename=\"missing.spd\"/>".into(), "missing.spd"),
    ];
    for (parent, fragment, word) in cases {
        let tag = parent.split(' ').next().unwrap_or_default();
        let xml = format!(
            "<scene version=\"3.0.0\">\n<shape type=\"sphere\"><{parent}>\n  {fragment}</{tag}></shape></scene>"
        );
        let e = load_str(&xml, "test.xml", Path::new("."), &LoadOptions::default())
            .expect_err(&fragment)
            .to_string();
        assert!(
            e.starts_with("test.xml:3:3:") && e.contains(word),
            "{fragment}: {e}"
        );
    }
}

/// A box whose walls and light are all sampled spectra (Mitsuba's Cornell
/// box reflectances), rendered by vlf's reference path tracer: its mean
/// colour against Mitsuba's `scalar_rgb` render of the same file (4096
/// samples per pixel).
#[test]
fn a_spectral_box_renders_as_in_mitsuba() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/spectrum");
    let text = std::fs::read_to_string(dir.join("reference.tsv")).unwrap();
    let row = text
        .lines()
        .find(|l| l.starts_with("scene\tcbox_spectral.xml\t"))
        .expect("the reference has the box's mean");
    let v: Vec<f32> = row
        .split('\t')
        .nth(2)
        .unwrap()
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    let mitsuba = Vec3::from_slice(&v);
    let loaded = vlf::mitsuba::load_file(&dir.join("cbox_spectral.xml"), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let view = &loaded.scene.views[0];
    let image = vlf::reference::render(&loaded.scene, view, 256, None);
    let mean = image.pixels.iter().copied().sum::<Vec3>() / image.pixels.len() as f32;
    // Measured 0.6% apart (both images are noisy). Reading the white wall
    // without Mitsuba's D65 weighting would make it (0.885, 0.699, 0.666)
    // instead of (0.735, 0.736, 0.736): 20% more red, 10% less blue.
    assert!(
        within(mean, mitsuba, 0.02, 0.0),
        "vlf {mean} vs Mitsuba {mitsuba}"
    );
}
