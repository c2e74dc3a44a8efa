//! Glass end to end: Mitsuba's `dielectric` and `thindielectric` read
//! without `--approximate`, a slab's transmission and reflectance against
//! their closed forms (normal and oblique incidence), the direct light
//! through a thin pane, a glass sphere and a pane in the paper's box against
//! Mitsuba 3 (`tests/data/glass`, reference by `scripts/glass_reference.py`),
//! and the field file.

mod common;

use glam::Vec3;
use std::path::{Path, PathBuf};
use vlf::build::build_field_quietly;
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::image::Image;
use vlf::metrics::compare;
use vlf::mitsuba::{load_file, load_str, LoadOptions};
use vlf::propagate::PropagationParams;
use vlf::render::{render, RenderSettings};
use vlf::scene::coat::{fresnel_dielectric, Coat};
use vlf::scene::Scene;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/glass")
        .join(name)
}

fn scene_of(body: &str) -> Scene {
    let xml = format!("<scene version=\"3.0.0\">{body}</scene>");
    load_str(&xml, "glass.xml", Path::new("."), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("loads without --approximate: {e}"))
        .scene
}

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    common::build(scene, "glass", n, m)
}

/// A narrow camera at `origin` looking at the world origin, 16 x 16.
fn camera(origin: Vec3) -> String {
    format!(
        r#"<sensor type="perspective"><float name="fov" value="4"/>
        <transform name="to_world"><lookat origin="{},{},{}" target="0,0,0" up="0,1,0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>"#,
        origin.x, origin.y, origin.z
    )
}

/// A glass slab 2 x 2 x 0.4 (index 1.5 in vacuum) at the origin, its
/// faces' normals along +-z, turned by `angle` degrees about +y.
fn slab(angle: f32) -> String {
    format!(
        r#"<shape type="cube"><transform name="to_world"><scale x="1" y="1" z="0.2"/><rotate y="1" angle="{angle}"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1"/></bsdf></shape>"#
    )
}

/// An emitter of radiance 1, 4 x 4, centred at `at` and facing the origin:
/// large enough to fill the view through the slab, small enough that the
/// light the slab sends the other way (reflected in the transmission tests,
/// transmitted in the reflection tests) misses it.
fn wall_light(at: Vec3) -> String {
    format!(
        r#"<shape type="rectangle"><transform name="to_world"><scale value="2"/><lookat origin="{},{},{}" target="0,0,0" up="0,1,0"/></transform>
        <emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>"#,
        at.x, at.y, at.z
    )
}

/// The mean of the centre 4 x 4 pixels of the scene's view, followed
/// through enough specular bounces for the slab's inner reflections.
fn centre(scene: &Scene) -> f32 {
    let field = build(scene, 60, 6);
    let settings = RenderSettings {
        specular_depth: 24,
        ..RenderSettings::default()
    };
    let image = render(&field, &field.views[0], &settings);
    let mut sum = 0.0;
    for y in 6..10 {
        for x in 6..10 {
            sum += image.get(x, y).x;
        }
    }
    sum / 16.0
}

/// The unpolarised Fresnel reflectance of index 1.5 at `degrees` from the
/// normal, and a lossless slab's transmittance and reflectance summed over
/// its inner reflections (incoherently, as Mitsuba's RGB variants do):
/// `T = (1 - F) / (1 + F)`, `R = 2F / (1 + F)`.
fn slab_closed_form(degrees: f32) -> (f32, f32) {
    let f = fresnel_dielectric(degrees.to_radians().cos(), 1.5);
    ((1.0 - f) / (1.0 + f), 2.0 * f / (1.0 + f))
}

#[test]
fn a_slab_transmits_as_its_closed_form_at_normal_and_oblique_incidence() {
    // Normal: T = 0.9231; at 60 degrees T = 0.8319 (F = 0.0918). Without
    // the change of index on the radiance (eta^2 in and out not undone)
    // the slab would pass T exactly, 1 - F as F: 0.96 at normal incidence.
    for angle in [0.0f32, 40.0, 60.0] {
        let scene = scene_of(&format!(
            "{}{}{}",
            slab(angle),
            wall_light(Vec3::new(0.0, 0.0, -6.0)),
            camera(Vec3::new(0.0, 0.0, 6.0))
        ));
        let (t, _) = slab_closed_form(angle);
        let got = centre(&scene);
        eprintln!("slab at {angle} degrees: transmitted {got:.4}, closed form {t:.4}");
        assert!((got - t).abs() < 0.004, "{angle}: {got} against {t}");
    }
}

#[test]
fn a_slab_reflects_as_its_closed_form_at_normal_and_oblique_incidence() {
    // The eye at `angle` from the slab's normal, the light where the slab
    // mirrors it, nothing behind: R = 0.0741 at 30 degrees, 0.1682 at 60.
    for angle in [30.0f32, 60.0] {
        let a = angle.to_radians();
        let (eye, light) = (
            Vec3::new(-a.sin(), 0.0, a.cos()) * 6.0,
            Vec3::new(a.sin(), 0.0, a.cos()) * 6.0,
        );
        let scene = scene_of(&format!(
            "{}{}{}",
            slab(0.0),
            wall_light(light),
            camera(eye)
        ));
        let (_, r) = slab_closed_form(angle);
        let got = centre(&scene);
        eprintln!("slab at {angle} degrees: reflected {got:.4}, closed form {r:.4}");
        assert!((got - r).abs() < 0.004, "{angle}: {got} against {r}");
    }
}

#[test]
fn propagation_carries_a_slab_s_transmission_into_its_stored_radiance() {
    // The eye reads the slab's stored radiance at once (specular depth 0):
    // what propagation pulled through both faces and the inner reflections,
    // cycle by cycle, with the emission carried by the field (`--direct
    // field`; sampled, the lamp's light through glass is left to photons).
    // Measured 2026-12-16: 0.9231 at normal incidence (the closed form) and
    // 0.9153 at 40 degrees (0.9125: the slots' directions are the field's,
    // m = 6, not the camera's).
    for angle in [0.0f32, 40.0] {
        let scene = scene_of(&format!(
            "{}{}{}",
            slab(angle),
            wall_light(Vec3::new(0.0, 0.0, -6.0)),
            camera(Vec3::new(0.0, 0.0, 6.0))
        ));
        let params = PropagationParams {
            direct: vlf::propagate::DirectLighting::Field,
            ..PropagationParams::default()
        };
        let field = build_field_quietly(&scene, "glass", FieldParams { n: 60, m: 6 }, &params);
        let settings = RenderSettings {
            specular_depth: 0,
            ..RenderSettings::default()
        };
        let image = render(&field, &field.views[0], &settings);
        let got = (6..10)
            .flat_map(|y| (6..10).map(move |x| (x, y)))
            .map(|(x, y)| image.get(x, y).x)
            .sum::<f32>()
            / 16.0;
        let (t, _) = slab_closed_form(angle);
        eprintln!("slab at {angle} degrees, stored: {got:.4}, closed form {t:.4}");
        assert!((got - t).abs() < 0.01, "{angle}: {got} against {t}");
    }
}

/// A 4 x 4 floor facing up under a point light 2 above its centre, with a
/// thin pane (index 1.5, transmittance 0.8, no reflection) 1 above the
/// floor over its `x > 0` half.
fn floor_under_a_pane(light: &str) -> LightField {
    let scene = scene_of(&format!(
        r#"<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
        <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale x="1" y="1" z="2"/><translate x="1.05" y="1"/></transform>
            <bsdf type="thindielectric"><float name="int_ior" value="1.5"/>
            <rgb name="specular_reflectance" value="0"/><rgb name="specular_transmittance" value="0.8"/></bsdf></shape>
        {light}
        {}"#,
        camera(Vec3::new(0.0, 5.0, 5.0))
    ));
    build(&scene, 60, 6)
}

/// Each floor element's irradiance against the light's closed form times
/// the pane's `kt (1 - R')` where the light crosses it, `R' = 2R / (1 + R)`
/// the pane's reflectance, away from its shadow's edge.
fn check_pane(field: &LightField, open: impl Fn(Vec3) -> f32, tolerance: f32) {
    let geo = &field.geometry;
    let light = Vec3::new(0.0, 2.0, 0.0);
    let (mut worst, mut under) = (0.0f32, 0);
    for e in 0..geo.elements.len() {
        let p = geo.elements.position[e];
        if p.y.abs() > 1e-3 || p.x.abs() < 0.25 || p.x.abs() > 1.6 || p.z.abs() > 1.6 {
            continue;
        }
        let cos = (light - p).normalize().y;
        let r = fresnel_dielectric(cos, 1.5);
        let pane = if p.x > 0.0 {
            under += 1;
            0.8 * (1.0 - 2.0 * r / (1.0 + r))
        } else {
            1.0
        };
        let expected = open(p) * pane;
        let got = field.radiance.irradiance[e].x;
        worst = worst.max((got - expected).abs() / expected);
    }
    assert!(under > 50, "{under} elements under the pane");
    eprintln!("worst relative error {worst:.4}");
    assert!(worst < tolerance, "{worst}");
}

#[test]
fn a_thin_pane_passes_its_transmittance_of_the_direct_light() {
    // Near exact for a point light (one shadow ray; measured 2026-12-16:
    // worst relative error 4e-4, 6e-4 for the sphere light below); the
    // pane taken as opaque, as shadow rays took any surface before, leaves
    // the elements under it black (error 1).
    let field = floor_under_a_pane(
        r#"<emitter type="point"><point name="position" x="0" y="2" z="0"/><rgb name="intensity" value="1"/></emitter>"#,
    );
    check_pane(
        &field,
        |p| {
            let d = Vec3::new(0.0, 2.0, 0.0) - p;
            d.normalize().y / d.length_squared()
        },
        1e-3,
    );
    // A small sphere light: the same, sampled (its closed form is a point
    // light's of its power, to within its radius squared over distance
    // squared, 0.1%, plus the samples' noise).
    let field = floor_under_a_pane(
        r#"<shape type="sphere"><point name="center" x="0" y="2" z="0"/><float name="radius" value="0.05"/>
            <emitter type="area"><rgb name="radiance" value="100"/></emitter></shape>"#,
    );
    let intensity = 100.0 * std::f32::consts::PI * 0.05 * 0.05;
    check_pane(
        &field,
        |p| {
            let d = Vec3::new(0.0, 2.0, 0.0) - p;
            intensity * d.normalize().y / d.length_squared()
        },
        0.03,
    );
}

#[test]
fn a_glass_sphere_and_a_pane_in_the_box_stay_close_to_mitsuba() {
    // Measured 2026-12-16, n = 150, m = 10 against 8192 spp: FLIP 0.055,
    // relMSE 0.0075. Without the photons through glass (no caustic under
    // the sphere, no light back up around the lamp): FLIP 0.096; with the
    // emitters' light through glass read off the field instead of traced
    // (a blotchy caustic) and the pane opaque to shadow rays (the sphere
    // behind it lit only by the field): FLIP 0.076, relMSE 0.0100.
    let reference = Image::load(&data("glass_box_reference.exr")).expect("reference");
    let scene = load_file(&data("glass_box.xml"), &LoadOptions::default())
        .expect("loads without --approximate")
        .scene;
    let field = build(&scene, 150, 10);
    let image = render(&field, &field.views[0], &RenderSettings::default());
    let m = compare(&reference, &image).expect("same size");
    eprintln!("glass_box, n = 150, m = 10: {m}");
    assert!(m.flip < 0.062, "{m}");
    assert!(m.relmse < 0.0095, "{m}");
}

#[test]
fn dielectrics_map_onto_glass_and_roughness_is_an_approximation() {
    let scene = scene_of(
        r#"<shape type="sphere"><bsdf type="dielectric"><string name="int_ior" value="water"/><string name="ext_ior" value="air"/>
            <rgb name="specular_transmittance" value="0.9,0.8,0.7"/></bsdf></shape>
        <shape type="rectangle"><bsdf type="thindielectric"/></shape>"#,
    );
    let (water, pane) = (&scene.objects[0], &scene.objects[1]);
    assert!(water.two_sided && pane.two_sided);
    let Coat::Glass(g) = water.material.coat else {
        panic!("{:?}", water.material.coat)
    };
    assert!((g.eta() - 1.333 / 1.000277).abs() < 1e-4 && !g.thin);
    assert_eq!(g.kt, Vec3::new(0.9, 0.8, 0.7));
    assert_eq!(water.material.ks, Vec3::ONE);
    let Coat::Glass(p) = pane.material.coat else {
        panic!("{:?}", pane.material.coat)
    };
    assert!(p.thin && (p.eta() - 1.5046 / 1.000277).abs() < 1e-4);
    // Rough glass is refused, then read as smooth glass with one warning.
    let rough = r#"<scene version="3.0.0"><shape type="sphere"><bsdf type="roughdielectric"><float name="alpha" value="0.2"/></bsdf></shape></scene>"#;
    let e = load_str(rough, "r.xml", Path::new("."), &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("roughdielectric"), "{e}");
    let options = LoadOptions {
        approximate: true,
        ..LoadOptions::default()
    };
    let l = load_str(rough, "r.xml", Path::new("."), &options).expect("approximated");
    assert!(matches!(l.scene.objects[0].material.coat, Coat::Glass(_)));
    assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
    // An index that is no medium, or not positive, names the place.
    for bad in [
        r#"<string name="int_ior" value="glas"/>"#,
        r#"<float name="int_ior" value="-1.5"/>"#,
    ] {
        let xml = format!(
            "<scene version=\"3.0.0\">\n<shape type=\"sphere\"><bsdf type=\"dielectric\">{bad}</bsdf></shape></scene>"
        );
        let e = load_str(&xml, "b.xml", Path::new("."), &LoadOptions::default()).unwrap_err();
        assert!(e.to_string().starts_with("b.xml:2:"), "{e}");
    }
}

#[test]
fn glass_survives_the_field_file() {
    let scene = scene_of(&format!(
        "{}{}{}",
        slab(30.0),
        wall_light(Vec3::new(0.0, 0.0, -6.0)),
        camera(Vec3::new(0.0, 0.0, 6.0))
    ));
    let field = build(&scene, 30, 4);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("g.vlf");
    field.save(&path).expect("saves");
    let bytes = std::fs::read(&path).expect("reads");
    let read = LightField::from_bytes(&bytes, "g.vlf").expect("loads");
    assert_eq!(read.geometry.materials, field.geometry.materials);
    // A glass index of 0 or a thin flag of 2 is refused, naming the file.
    let materials = bytes
        .windows(4)
        .position(|w| w == 3u32.to_le_bytes())
        .expect("the glass coat's kind");
    for (offset, value) in [(4, 0u32), (20, 2u32)] {
        let mut b = bytes.clone();
        b[materials + offset..materials + offset + 4].copy_from_slice(&value.to_le_bytes());
        let e = LightField::from_bytes(&common::field_bytes::restamp(b), "g.vlf").unwrap_err();
        assert!(e.to_string().contains("glass"), "{e}");
    }
    let settings = RenderSettings::default();
    assert_eq!(
        render(&read, &read.views[0], &settings),
        render(&field, &field.views[0], &settings)
    );
}

#[test]
fn the_built_in_path_tracer_refracts_as_mitsuba_does() {
    // Measured 2026-12-16 at 1024 spp: FLIP 0.040 (Mitsuba's own 1024-spp
    // image against its 8192: 0.034, the noise of both). Glass read as a
    // mirror of its Fresnel reflectance alone would leave the sphere black
    // and the floor without its caustic.
    let reference = Image::load(&data("glass_box_reference.exr")).expect("reference");
    let scene = load_file(&data("glass_box.xml"), &LoadOptions::default())
        .expect("loads")
        .scene;
    let image = vlf::reference::render(&scene, &scene.views[0], 1024, None);
    let m = compare(&reference, &image).expect("same size");
    eprintln!("glass_box, vlf reference at 1024 spp: {m}");
    assert!(m.flip < 0.046, "{m}");
}
