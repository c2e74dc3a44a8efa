//! Textures end to end: the textured box (`tests/data/textures`, made by
//! `scripts/texture_reference.py`) against its Mitsuba 3 reference, the
//! elements' albedos, and the textures in the field file.

mod common;

use common::field_bytes::restamp;
use std::path::{Path, PathBuf};
use vlf::fieldfile::LightField;
use vlf::image::Image;
use vlf::metrics::compare;
use vlf::mitsuba::{load_file, LoadOptions};
use vlf::render::{render, RenderSettings};
use vlf::scene::Scene;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/textures")
        .join(name)
}

fn textured_box() -> Scene {
    load_file(&data("textured_box.xml"), &LoadOptions::default())
        .expect("the textured box loads without --approximate")
        .scene
}

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    common::build(scene, "textured_box", n, m)
}

#[test]
fn textured_box_stays_close_to_mitsuba() {
    let reference = Image::load(&data("reference.exr")).expect("reference");
    let field = build(&textured_box(), 150, 10);
    let image = render(&field, &field.views[0], &RenderSettings::default());
    let m = compare(&reference, &image).expect("same size");
    eprintln!("textured box, n = 150, m = 10: {m}");
    // Measured 2026-12-16: FLIP 0.0343, relMSE 0.00200 (the reference is
    // 4096 spp; vlf's image is deterministic). Each mechanism broken in turn
    // (measured the same day): the eye reading the textures' means, as vlf
    // did before, 0.180; propagation using the means for the elements'
    // albedos (the mirror wall then shows a flat back wall), 0.046; the
    // bitmap's v flipped, 0.166; the sphere's u and v axes swapped, 0.053.
    assert!(m.flip < 0.040, "{m}");
    assert!(m.relmse < 0.003, "{m}");
}

#[test]
fn elements_carry_the_checkerboard_and_its_mean() {
    let scene = textured_box();
    let field = build(&scene, 100, 8);
    let geo = &field.geometry;
    // The back wall (object 2): squares of 0.8 grey and (0.6, 0.25, 0.1).
    let wall: Vec<usize> = (0..geo.elements.len())
        .filter(|&e| geo.primitives[geo.elements.prim[e] as usize].object == 2)
        .collect();
    assert!(wall.len() > 1000, "{} elements", wall.len());
    let kd: Vec<glam::Vec3> = wall.iter().map(|&e| geo.element_kd(e)).collect();
    let light = kd
        .iter()
        .filter(|k| (**k - glam::Vec3::splat(0.8)).length() < 1e-4);
    let dark = kd
        .iter()
        .filter(|k| (**k - glam::Vec3::new(0.6, 0.25, 0.1)).length() < 1e-4);
    let (light, dark) = (light.count(), dark.count());
    // Nine squares of each colour across (to_uv scales by 3), a cell about
    // 1/50 of the wall: most elements lie inside one square, the rest
    // straddle a line and mix the two.
    let mixed = wall.len() - light - dark;
    assert!(
        light > wall.len() / 3 && dark > wall.len() / 3,
        "{light} {dark} {mixed}"
    );
    assert!(
        mixed > 0 && mixed < wall.len() / 4,
        "{light} {dark} {mixed}"
    );
    let mean = kd.iter().copied().sum::<glam::Vec3>() / kd.len() as f32;
    let want = glam::Vec3::new(0.7, 0.525, 0.45);
    assert!((mean - want).abs().max_element() < 0.01, "{mean}");
    // The material keeps the mean, for what reads one colour per object.
    assert!((geo.materials[2].kd - want).abs().max_element() < 1e-6);
}

#[test]
fn a_textured_field_round_trips_through_its_file() {
    let field = build(&textured_box(), 48, 4);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("t.vlf");
    field.save(&path).expect("saves");
    let back = LightField::load(&path).expect("loads");
    assert_eq!(back.geometry.textures, field.geometry.textures);
    let settings = RenderSettings::default();
    let (a, b) = (
        render(&field, &field.views[0], &settings),
        render(&back, &back.views[0], &settings),
    );
    assert_eq!(a.pixels, b.pixels);
}

/// The bytes of a saved field, its textures section's start and length
/// (the lights section follows it, then the trailer).
fn saved(field: &LightField) -> (Vec<u8>, usize, usize) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("f.vlf");
    field.save(&path).expect("saves");
    let bytes = std::fs::read(&path).expect("reads");
    let len = vlf::fieldfile::textures::encode(&field.geometry.textures).len();
    let lights = vlf::fieldfile::lights::encode(&field.geometry.lights).len();
    (
        bytes.clone(),
        bytes.len() - 16 - lights - 4 - len - 4,
        len + 4,
    )
}

/// A version 4 file's bytes as version 3 wrote them: each material without its coat word.
fn as_version_3(bytes: &[u8]) -> Vec<u8> {
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let json = word(16);
    let count = word(20 + json);
    let first = 24 + json;
    let mut old = bytes[..first].to_vec();
    for m in 0..count {
        let at = first + 44 * m;
        assert_eq!(word(at + 40), 0, "material {m} has a coat");
        old.extend_from_slice(&bytes[at..at + 40]);
    }
    old.extend_from_slice(&bytes[first + 44 * count..]);
    old[8..12].copy_from_slice(&3u32.to_le_bytes());
    old
}

#[test]
fn versions_2_and_3_still_load_and_others_are_refused() {
    let field = build(&vlf::mitsuba::demo_scene(), 32, 4);
    let (bytes, at, len) = saved(&field);
    let settings = RenderSettings::default();
    let image = render(&field, &field.views[0], &settings).pixels;
    // Version 3 is version 4 without the lights section and the
    // materials' coats.
    let trailer = bytes.len() - 16;
    let mut unlit = bytes[..at + len].to_vec();
    unlit.extend_from_slice(&bytes[trailer..]);
    let v3 = as_version_3(&unlit);
    let shift = unlit.len() - v3.len();
    let old = LightField::from_bytes(&restamp(v3.clone()), "v3.vlf").expect("version 3 loads");
    assert_eq!(render(&old, &old.views[0], &settings).pixels, image);
    // Version 2 is version 3 without the textures section.
    let at = at - shift;
    let mut old = v3[..at].to_vec();
    old.extend_from_slice(&v3[at + len..]);
    old[8..12].copy_from_slice(&2u32.to_le_bytes());
    let old = LightField::from_bytes(&restamp(old), "old.vlf").expect("version 2 loads");
    assert_eq!(render(&old, &old.views[0], &settings).pixels, image);
    let mut next = bytes.clone();
    next[8..12].copy_from_slice(&5u32.to_le_bytes());
    let Err(err) = LightField::from_bytes(&restamp(next), "new.vlf") else {
        panic!("version 5 loaded");
    };
    assert_eq!(
        err.to_string(),
        "new.vlf: field file format version 5, this vlf reads versions 2 to 4"
    );
}

#[test]
fn damaged_textures_are_an_error_not_a_panic() {
    let field = build(&textured_box(), 32, 4);
    let (bytes, at, len) = saved(&field);
    // The first texture is the checkerboard the cube and mirror read; the
    // bitmaps follow. Every 4-byte word of the section set to a huge value:
    // refused or still valid, never a panic or a huge allocation.
    let mut refused = 0;
    for word in (at + 4..at + len).step_by(4).take(400) {
        let mut b = bytes.clone();
        b[word..word + 4].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
        match LightField::from_bytes(&restamp(b), "t.vlf") {
            Err(e) => {
                let text = e.to_string();
                assert!(text.starts_with("t.vlf: damaged field file: "), "{text}");
                refused += 1;
            }
            Ok(f) => assert_eq!(
                f.geometry.textures.textures.len(),
                field.geometry.textures.textures.len()
            ),
        }
    }
    assert!(refused > 10, "{refused}");
    let mut b = bytes.clone();
    b[at..at + 4].copy_from_slice(&((len - 4) as u32 - 1).to_le_bytes());
    let Err(err) = LightField::from_bytes(&restamp(b), "t.vlf") else {
        panic!("a short section loaded");
    };
    assert!(err.to_string().contains("damaged field file"), "{err}");
}

#[test]
fn a_missing_image_is_refused_with_its_place() {
    let dir = tempfile::tempdir().expect("temp dir");
    let xml = std::fs::read_to_string(data("textured_box.xml")).expect("scene");
    let scene = dir.path().join("box.xml");
    std::fs::write(&scene, xml).expect("writes");
    std::fs::copy(data("floor.obj"), dir.path().join("floor.obj")).expect("copies");
    std::fs::copy(data("floor.png"), dir.path().join("floor.png")).expect("copies");
    // globe.png is missing.
    let err = load_file(&scene, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    let place = format!("{}:36:24: texture file '", scene.display());
    assert!(err.starts_with(&place), "{err}");
    assert!(err.contains("globe.png"), "{err}");
    let options = LoadOptions {
        approximate: true,
        ..Default::default()
    };
    let loaded = load_file(&scene, &options).expect("approximated");
    assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
    assert!(loaded.warnings[0].ends_with("approximated by 0.5 grey"));
}
