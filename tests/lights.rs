//! Lights that are no surface end to end: point, spot and directional
//! lights and the environment (constant, envmap) read from Mitsuba scenes
//! (`tests/data/lights`, references made by `scripts/lights_reference.py`),
//! their closed-form irradiance on a plane, their books, the field file,
//! and the loader's errors.

mod common;

use common::field_bytes::restamp;
use glam::Vec3;
use std::f32::consts::PI;
use std::path::{Path, PathBuf};
use vlf::fieldfile::LightField;
use vlf::image::Image;
use vlf::metrics::{compare, Metrics};
use vlf::mitsuba::{load_file, load_str, LoadOptions};
use vlf::render::{render, RenderSettings};
use vlf::scene::Scene;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/lights")
        .join(name)
}

fn load(name: &str) -> Scene {
    load_file(&data(name), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{name} loads without --approximate: {e}"))
        .scene
}

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    common::build(scene, "lights", n, m)
}

/// The scene's default view at n = 150, m = 10 against its reference.
fn against_mitsuba(scene: &str) -> Metrics {
    let reference = Image::load(&data(&format!("{scene}_reference.exr"))).expect("reference");
    let field = build(&load(&format!("{scene}.xml")), 150, 10);
    let image = render(&field, &field.views[0], &RenderSettings::default());
    let m = compare(&reference, &image).expect("same size");
    eprintln!("{scene}, n = 150, m = 10: {m}");
    m
}

// Measured 2026-12-16 (references at 2048 spp; two such references of
// `lamps_box` differ by FLIP 0.032 from their noise alone, vlf's image is
// smooth). Each mechanism broken in turn, measured the same day, is named
// beside each test.

#[test]
fn point_and_spot_lights_in_a_box_stay_close_to_mitsuba() {
    // FLIP 0.069, relMSE 0.0030. Without the glossy sphere's highlight of
    // the point light: FLIP 0.076, relMSE 0.0053; the spot without its
    // falloff (full intensity to the cutoff): FLIP 0.106, relMSE 0.032.
    let m = against_mitsuba("lamps_box");
    assert!(m.flip < 0.074, "{m}");
    assert!(m.relmse < 0.0040, "{m}");
}

#[test]
fn an_environment_map_lights_an_open_scene_as_in_mitsuba() {
    // FLIP 0.033, relMSE 0.0088. The map read turned by 180 degrees about
    // +y: FLIP 0.31; sampled without the map's brightness (by the cosine
    // alone): FLIP 0.066, relMSE 0.10.
    let m = against_mitsuba("sky");
    assert!(m.flip < 0.040, "{m}");
    assert!(m.relmse < 0.012, "{m}");
}

#[test]
fn a_constant_sky_and_a_sun_stay_close_to_mitsuba() {
    // FLIP 0.049, relMSE 0.0029. Without the glossy sphere's highlight of
    // the sun: FLIP 0.060, relMSE 0.0073.
    let m = against_mitsuba("sun");
    assert!(m.flip < 0.055, "{m}");
    assert!(m.relmse < 0.0038, "{m}");
}

/// A one-sided black-backed floor (a 4 x 4 rectangle facing up) under
/// `emitters`: nothing else to bounce light, so each element's irradiance
/// is the lights' direct light alone.
fn floor_under(emitters: &str) -> LightField {
    let xml = format!(
        r#"<scene version="3.0.0">
        <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
        {emitters}
        <sensor type="perspective"><transform name="to_world"><lookat origin="0,3,3" target="0,0,0" up="0,1,0"/></transform>
            <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film></sensor>
        </scene>"#
    );
    let scene = load_str(&xml, "floor.xml", Path::new("."), &LoadOptions::default())
        .expect("loads")
        .scene;
    build(&scene, 60, 6)
}

/// Each element's irradiance against `expected` at its position, within
/// `tolerance` relative to the largest expected value.
fn check_floor(field: &LightField, tolerance: f32, expected: impl Fn(Vec3) -> Vec3) {
    let geo = &field.geometry;
    let peak = (0..geo.elements.len())
        .map(|e| expected(geo.elements.position[e]).max_element())
        .fold(0.0f32, f32::max);
    assert!(peak > 0.0);
    let mut worst = 0.0f32;
    for e in 0..geo.elements.len() {
        let p = geo.elements.position[e];
        let got = field.radiance.irradiance[e];
        let error = (got - expected(p)).abs().max_element() / peak;
        worst = worst.max(error);
        assert!(
            error <= tolerance,
            "element {e} at {p}: {got} against {}",
            expected(p)
        );
    }
    eprintln!("worst error {worst} of the peak {peak}");
}

#[test]
fn a_point_light_lights_a_plane_by_the_inverse_square_and_the_cosine() {
    let field = floor_under(
        r#"<emitter type="point"><point name="position" x="0.5" y="1" z="0"/><rgb name="intensity" value="2,3,4"/></emitter>"#,
    );
    let light = Vec3::new(0.5, 1.0, 0.0);
    // An element's irradiance is the mean over its footprint; the elements
    // are small against the light's height, so the centre's value is close.
    check_floor(&field, 0.02, |p| {
        let to = light - p;
        Vec3::new(2.0, 3.0, 4.0) * (to.y / to.length()) / to.length_squared()
    });
}

#[test]
fn a_directional_light_and_an_open_constant_sky_light_a_plane_evenly() {
    let field = floor_under(
        r#"<emitter type="directional"><vector name="direction" x="1" y="-2" z="0"/><rgb name="irradiance" value="1.5"/></emitter>
        <emitter type="constant"><rgb name="radiance" value="0.25"/></emitter>"#,
    );
    // E cos + pi L: cos = 2 / sqrt 5.
    let expected = Vec3::splat(1.5 * 2.0 / 5f32.sqrt() + PI * 0.25);
    check_floor(&field, 0.01, |_| expected);
}

#[test]
fn the_books_count_what_the_lights_deliver() {
    let field = floor_under(
        r#"<emitter type="point"><point name="position" x="0" y="1" z="0"/><rgb name="intensity" value="1"/></emitter>"#,
    );
    let first = &field.build.cycles[0];
    // The floor (16 m^2) receives of the point light (4 pi W) the share
    // its solid angle seen from the light holds: 4 atan(4 / (2 sqrt(9)))
    // sr of 4 pi for a 4 x 4 square 1 below (the solid angle of a
    // rectangle of half-sides a, b at height h: 4 atan(ab / (h sqrt(a^2 +
    // b^2 + h^2)))).
    let solid = 4.0 * (4.0f32 / (1.0 * 9f32.sqrt())).atan();
    let delivered = solid; // W, for an intensity of 1 W/sr
    assert!(
        (first.shot[0] - delivered).abs() < 0.03 * delivered,
        "{first:?} against {delivered}"
    );
    // Half absorbed, half reflected and escaping (nothing is above).
    for c in &field.build.cycles {
        let residual = c.residual.iter().map(|r| r.abs()).fold(0.0, f32::max);
        assert!(residual < 0.02 * delivered, "{c:?}");
    }
}

#[test]
fn lights_travel_in_the_field_file() {
    let field = build(&load("sun.xml"), 60, 6);
    let path = std::env::temp_dir().join(format!("vlf-lights-{}.vlf", std::process::id()));
    field.save(&path).expect("saves");
    let back = LightField::load(&path).expect("loads");
    std::fs::remove_file(&path).ok();
    assert_eq!(back.geometry.lights, field.geometry.lights);
    let settings = RenderSettings::default();
    let view = &field.views[0];
    assert_eq!(
        render(&back, view, &settings).pixels,
        render(&field, view, &settings).pixels
    );
}

fn load_error(emitters: &str) -> String {
    let xml = format!(
        r#"<scene version="3.0.0">
<shape type="sphere"/>
{emitters}
</scene>"#
    );
    load_str(&xml, "lights.xml", &data(""), &LoadOptions::default())
        .expect_err("refused")
        .to_string()
}

#[test]
fn bad_lights_are_refused_with_their_place() {
    let e = load_error(
        r#"<emitter type="spot"><float name="cutoff_angle" value="10"/><float name="beam_width" value="20"/></emitter>"#,
    );
    assert!(
        e.starts_with("lights.xml:3:") && e.contains("beam_width 20"),
        "{e}"
    );
    let e = load_error(
        r#"<emitter type="constant"/>
<emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>"#,
    );
    assert!(
        e.starts_with("lights.xml:4:1") && e.contains("already has an environment"),
        "{e}"
    );
    let e = load_error(
        r#"<emitter type="envmap"><string name="filename" value="no-such.exr"/></emitter>"#,
    );
    assert!(
        e.starts_with("lights.xml:3:") && e.contains("no-such.exr"),
        "{e}"
    );
    let e = load_error(
        r#"<emitter type="envmap"><string name="filename" value="sky.exr"/><transform name="to_world"><scale value="2"/></transform></emitter>"#,
    );
    assert!(e.contains("must be a rotation"), "{e}");
    let e = load_error(r#"<emitter type="sunsky"/>"#);
    assert!(
        e.starts_with("lights.xml:3:1") && e.contains("sunsky"),
        "{e}"
    );
    let e = load_error(r#"<emitter type="point"><rgb name="intensity" value="-1"/></emitter>"#);
    assert!(e.starts_with("lights.xml:"), "{e}");
}

#[test]
fn damaged_lights_are_an_error_not_a_panic() {
    let mut scene = load("sky.xml");
    // The map and a lamp of each kind.
    let lamps = load("lamps_box.xml").lights.delta;
    scene.lights.delta.extend(lamps);
    scene
        .lights
        .delta
        .push(vlf::scene::lights::Light::Directional {
            direction: Vec3::NEG_Y,
            irradiance: Vec3::ONE,
        });
    let field = build(&scene, 32, 4);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("f.vlf");
    field.save(&path).expect("saves");
    let bytes = std::fs::read(&path).expect("reads");
    let len = vlf::fieldfile::lights::encode(&field.geometry.lights).len();
    let at = bytes.len() - 16 - len;
    // Every word of the lights (and the start of the map) set to a huge
    // value or a negative float: refused or still valid, never a panic or
    // a huge allocation.
    let mut refused = 0;
    for word in (at..at + len).step_by(4).take(120) {
        for value in [0xFFFF_FFF0u32, (-1.0f32).to_bits()] {
            let mut b = bytes.clone();
            b[word..word + 4].copy_from_slice(&value.to_le_bytes());
            match LightField::from_bytes(&restamp(b), "l.vlf") {
                Err(e) => {
                    let text = e.to_string();
                    assert!(text.starts_with("l.vlf: damaged field file: "), "{text}");
                    refused += 1;
                }
                Ok(f) => assert!(f.geometry.lights.check().is_ok()),
            }
        }
    }
    assert!(refused > 60, "{refused}");
}

#[test]
fn a_radiance_hdr_map_reads_as_the_same_map_in_exr() {
    let exr = load("sky.xml");
    let dir = tempfile::tempdir().expect("temp dir");
    let map = Image::load(&data("sky.exr")).expect("map");
    let pixels: Vec<image::Rgb<f32>> = map
        .pixels
        .iter()
        .map(|p| image::Rgb(p.to_array()))
        .collect();
    let file = std::fs::File::create(dir.path().join("sky.hdr")).expect("creates");
    image::codecs::hdr::HdrEncoder::new(file)
        .encode(&pixels, map.width as usize, map.height as usize)
        .expect("encodes");
    let xml = std::fs::read_to_string(data("sky.xml"))
        .expect("scene")
        .replace("sky.exr", "sky.hdr");
    let hdr = load_str(&xml, "sky.xml", dir.path(), &LoadOptions::default())
        .expect("loads")
        .scene;
    let (a, b) = (exr.lights, hdr.lights);
    for i in 0..200 {
        let t = i as f32 * 0.37;
        let d = Vec3::new(t.sin() * (0.7 * t).cos(), (0.3 * t).cos(), t.cos()).normalize();
        let (x, y) = (a.escaped(d), b.escaped(d));
        // RGBE keeps 8 bits of mantissa per channel.
        assert!(
            (x - y).abs().max_element() <= 0.01 * x.max_element(),
            "{d}: {x} against {y}"
        );
    }
}

#[test]
fn the_built_in_path_tracer_sees_the_lights_as_mitsuba_does() {
    // Measured 2026-12-16 at 256 spp: FLIP 0.043, 0.014, 0.015 (its noise
    // and the references'). The environment's samples not weighted against
    // the BSDF's (both counted in full): sky FLIP 0.11.
    for (scene, limit) in [("lamps_box", 0.05), ("sky", 0.02), ("sun", 0.02)] {
        let reference = Image::load(&data(&format!("{scene}_reference.exr"))).expect("reference");
        let loaded = load(&format!("{scene}.xml"));
        let image = vlf::reference::render(&loaded, &loaded.views[0], 256, None);
        let m = compare(&reference, &image).expect("same size");
        eprintln!("{scene}, vlf reference at 256 spp: {m}");
        assert!(m.flip < limit, "{scene}: {m}");
    }
}

#[test]
fn hidden_emitters_are_black_to_the_eye_and_still_light_the_scene() {
    let xml = std::fs::read_to_string(data("sky.xml"))
        .expect("scene")
        .replace(
            r#"<integer name="max_depth" value="-1"/>"#,
            r#"<integer name="max_depth" value="-1"/><boolean name="hide_emitters" value="true"/>"#,
        );
    let loaded = load_str(&xml, "sky.xml", &data(""), &LoadOptions::default()).expect("loads");
    assert!(loaded.hide_emitters, "read without --approximate");
    let mut field = build(&loaded.scene, 60, 6);
    let view = &field.views[0];
    let settings = RenderSettings::default();
    let shown = render(&field, view, &settings);
    // What the CLI's build does with the scene's flag.
    field.build.hide_emitters = true;
    let hidden = render(&field, view, &settings);
    let (mut black, mut same, mut lit) = (0, 0, 0);
    for (a, b) in shown.pixels.iter().zip(&hidden.pixels) {
        if *b == Vec3::ZERO && *a != Vec3::ZERO {
            black += 1; // the sky behind the scene
        } else if a == b {
            same += 1;
        }
        if *b != Vec3::ZERO {
            lit += 1;
        }
    }
    let n = shown.pixels.len();
    // The top of the frame is sky; the floor and objects are lit by it and
    // the mirror sphere still reflects it.
    assert!(
        black > n / 10 && lit > n / 2,
        "{black} black, {lit} lit of {n}"
    );
    assert!(
        black + same > n * 99 / 100,
        "{black} black, {same} the same of {n}"
    );
    // The flag survives the file.
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("h.vlf");
    field.save(&path).expect("saves");
    assert!(LightField::load(&path).expect("loads").build.hide_emitters);
}
