//! Mitsuba's `plastic`, `roughplastic`, `conductor` (named or by `eta`/`k`),
//! `roughconductor`, `twosided`, constant `mask` and `principled` load
//! without `--approximate`, reflect as much as Mitsuba 3's do, survive the
//! field file, and bad parameters are errors naming the place.

use glam::Vec3;
use std::path::{Path, PathBuf};
use vlf::build::build_field_quietly;
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::mitsuba::{self, LoadOptions, LoadedScene, MitsubaError};
use vlf::propagate::PropagationParams;
use vlf::render::{render, RenderSettings};
use vlf::scene::{Coat, Material};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/materials")
        .join(name)
}

fn load_with(body: &str, approximate: bool) -> Result<LoadedScene, MitsubaError> {
    let xml = format!("<scene version=\"3.0.0\">\n{body}\n</scene>\n");
    mitsuba::load_str(
        &xml,
        "test.xml",
        &data(""),
        &LoadOptions {
            approximate,
            ..LoadOptions::default()
        },
    )
}

/// The material of a sphere with this `<bsdf>`, loaded without --approximate.
fn sphere(bsdf: &str) -> (Material, Vec<String>) {
    let l = load_with(&format!("<shape type=\"sphere\">{bsdf}</shape>"), false)
        .unwrap_or_else(|e| panic!("{bsdf}: {e}"));
    (l.scene.objects[0].material, l.warnings)
}

fn err(body: &str) -> String {
    match load_with(body, false) {
        Ok(_) => panic!("expected an error for {body}"),
        Err(e) => e.to_string(),
    }
}

/// What a surface sends back along a view at `cos` from its normal under
/// uniform light of radiance 1: by reciprocity, its albedo for light
/// arriving at `cos` (what scripts/materials_albedo.py has Mitsuba estimate).
fn uniform_response(m: &Material, cos: f32) -> Vec3 {
    m.specular_at(cos) + m.kd * m.diffuse_out(cos)
}

#[test]
fn every_test_sphere_loads_without_approximate() {
    let mut seen = 0;
    for entry in std::fs::read_dir(data("")).expect("tests/data/materials") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "xml") {
            continue;
        }
        let l =
            mitsuba::load_file(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let ball = l.scene.objects.last().expect("the test sphere").material;
        ball.check().expect("a valid material");
        if name == "principled" {
            assert!(
                l.warnings.len() == 1 && l.warnings[0].contains("principled"),
                "{:?}",
                l.warnings
            );
        } else {
            assert!(l.warnings.is_empty(), "{name}: {:?}", l.warnings);
        }
        seen += 1;
    }
    assert!(seen >= 8, "{seen} scenes");
}

#[test]
fn plastic_reflects_as_much_as_mitsubas() {
    let (m, warnings) =
        sphere("<bsdf type=\"plastic\"><rgb name=\"diffuse_reflectance\" value=\"0.5\"/></bsdf>");
    assert!(warnings.is_empty(), "{warnings:?}");
    let Coat::Dielectric(d) = m.coat else {
        panic!("{m:?}");
    };
    assert!((d.eta() - 1.49 / 1.000_277).abs() < 1e-5);
    assert_eq!(m.ks, Vec3::ONE);
    // Mitsuba 3 scalar_rgb (scripts/materials_albedo.py): albedo at cos 1, 0.5, 0.2.
    for (cos, mitsuba) in [(1.0, 0.52026), (0.5, 0.54457), (0.2, 0.66909)] {
        let a = uniform_response(&m, cos);
        assert!((a.x - mitsuba).abs() < 0.01, "cos {cos}: {a} vs {mitsuba}");
    }
    // At normal incidence the coat reflects ((n - 1) / (n + 1))^2.
    let n = d.eta();
    assert!((m.specular_at(1.0).x - ((n - 1.0) / (n + 1.0)).powi(2)).abs() < 1e-6);
}

#[test]
fn named_conductors_reflect_as_mitsubas() {
    // Mitsuba 3 scalar_rgb (scripts/materials_albedo.py).
    let cases = [
        (
            "Cu",
            [
                (1.0, [0.95202, 0.61979, 0.51055]),
                (0.5, [0.94592, 0.62593, 0.53183]),
                (0.2, [0.94552, 0.71899, 0.66147]),
            ],
        ),
        (
            "Au",
            [
                (1.0, [0.96668, 0.80201, 0.32412]),
                (0.5, [0.96221, 0.80437, 0.37118]),
                (0.2, [0.96130, 0.86316, 0.55728]),
            ],
        ),
    ];
    for (metal, albedos) in cases {
        for rough in ["", "rough"] {
            let (m, warnings) = sphere(&format!(
                "<bsdf type=\"{rough}conductor\"><string name=\"material\" value=\"{metal}\"/></bsdf>"
            ));
            assert!(warnings.is_empty(), "{warnings:?}");
            assert_eq!(m.kd, Vec3::ZERO);
            assert_eq!(m.glossiness, if rough.is_empty() { 0.0 } else { 0.1 });
            for (cos, mitsuba) in albedos {
                let a = m.specular_at(cos);
                assert!(
                    (a - Vec3::from_array(mitsuba)).abs().max_element() < 1e-3,
                    "{metal} cos {cos}: {a} vs {mitsuba:?}"
                );
            }
        }
    }
    // eta and k given: the same Fresnel reflectance; "none" is a mirror.
    let (m, _) = sphere(
        "<bsdf type=\"conductor\"><rgb name=\"eta\" value=\"0.2,0.9,1.1\"/>\
         <rgb name=\"k\" value=\"3.9,2.45,2.14\"/></bsdf>",
    );
    let f0 = |n: f32, k: f32| ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
    let want = Vec3::new(f0(0.2, 3.9), f0(0.9, 2.45), f0(1.1, 2.14));
    assert!((m.specular_at(1.0) - want).abs().max_element() < 1e-5);
    let (m, _) = sphere("<bsdf type=\"conductor\"/>");
    assert_eq!((m.coat, m.specular_at(0.3)), (Coat::None, Vec3::ONE));
}

#[test]
fn roughplastic_twosided_and_constant_mask_are_read() {
    let (m, _) = sphere(
        "<bsdf type=\"roughplastic\"><float name=\"alpha\" value=\"0.2\"/>\
         <string name=\"int_ior\" value=\"bk7\"/></bsdf>",
    );
    assert_eq!(m.glossiness, 0.2);
    assert!(matches!(m.coat, Coat::Dielectric(d) if (d.eta() - 1.5046 / 1.000_277).abs() < 1e-5));
    let l = load_with(
        "<shape type=\"sphere\"><bsdf type=\"twosided\"><bsdf type=\"plastic\"/></bsdf></shape>",
        false,
    )
    .unwrap();
    assert!(l.scene.objects[0].two_sided);
    assert!(matches!(
        l.scene.objects[0].material.coat,
        Coat::Dielectric(_)
    ));
    let inner = "<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.2,0.6,0.6\"/></bsdf>";
    let (m, warnings) = sphere(&format!(
        "<bsdf type=\"mask\"><float name=\"opacity\" value=\"1\"/>{inner}</bsdf>"
    ));
    assert!(warnings.is_empty());
    assert_eq!(m, sphere(inner).0);
    // Below 1 the light passing through cannot be represented.
    let half = format!(
        "<shape type=\"sphere\"><bsdf type=\"mask\"><float name=\"opacity\" value=\"0.5\"/>{inner}</bsdf></shape>"
    );
    assert!(err(&half).contains("opacity 0.5"));
    let l = load_with(&half, true).unwrap();
    assert!((l.scene.objects[0].material.kd - Vec3::new(0.1, 0.3, 0.3)).length() < 1e-6);
}

#[test]
fn principled_is_reduced_with_a_warning() {
    let (m, warnings) = sphere(
        "<bsdf type=\"principled\"><rgb name=\"base_color\" value=\"0.2,0.5,0.2\"/>\
         <float name=\"roughness\" value=\"0.4\"/><float name=\"sheen\" value=\"0.3\"/></bsdf>",
    );
    assert!(
        warnings.len() == 1 && warnings[0].contains("principled") && warnings[0].contains("sheen"),
        "{warnings:?}"
    );
    assert!((m.glossiness - 0.16).abs() < 1e-6);
    // specular 0.5 is Mitsuba's index 1.5.
    assert!(
        matches!(m.coat, Coat::Dielectric(d) if (d.eta() - 1.5).abs() < 1e-3),
        "{m:?}"
    );
    let (metal, _) = sphere(
        "<bsdf type=\"principled\"><rgb name=\"base_color\" value=\"0.9,0.6,0.2\"/>\
         <float name=\"metallic\" value=\"1\"/></bsdf>",
    );
    assert_eq!(metal.kd, Vec3::ZERO);
    assert!((metal.ks - Vec3::new(0.9, 0.6, 0.2)).length() < 1e-6);
    // A textured base colour (as Blender's exporter writes) is a textured
    // diffuse reflectance, without --approximate.
    let l = load_with(
        "<shape type=\"sphere\"><bsdf type=\"principled\">\
         <texture type=\"checkerboard\" name=\"base_color\"/></bsdf></shape>",
        false,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let m = l.scene.objects[0].material;
    let Coat::Dielectric(d) = m.coat else {
        panic!("{m:?}");
    };
    // The checkerboard's mean (0.4 and 0.2), through the coat.
    assert!(
        (m.kd - Vec3::splat(0.3 * (1.0 - d.fdr_ext()))).length() < 1e-5,
        "{m:?}"
    );
    let maps = l.scene.textures.objects[0].as_ref().expect("textured");
    assert!(maps.kd.is_some() && maps.ks.is_none());
}

#[test]
fn bad_material_parameters_are_errors_naming_the_place() {
    let cases = [
        (
            "<shape type=\"sphere\">\n<bsdf type=\"conductor\"><string name=\"material\" value=\"Unobtainium\"/></bsdf></shape>",
            "test.xml:3:24:",
            "Unobtainium",
        ),
        (
            "<shape type=\"sphere\">\n<bsdf type=\"plastic\"><float name=\"int_ior\" value=\"-1.5\"/></bsdf></shape>",
            "test.xml:3:22:",
            "int_ior",
        ),
        (
            "<shape type=\"sphere\">\n<bsdf type=\"plastic\"><float name=\"ext_ior\" value=\"0\"/></bsdf></shape>",
            "test.xml:3:22:",
            "> 0",
        ),
        (
            "<shape type=\"sphere\">\n<bsdf type=\"roughplastic\"><string name=\"int_ior\" value=\"jelly\"/></bsdf></shape>",
            "test.xml:3:27:",
            "jelly",
        ),
        (
            "<shape type=\"sphere\">\n<bsdf type=\"conductor\"><rgb name=\"eta\" value=\"-0.2,1,1\"/></bsdf></shape>",
            "test.xml:3:24:",
            "eta",
        ),
        (
            "<shape type=\"sphere\">\n<bsdf type=\"mask\"><float name=\"opacity\" value=\"1.5\"/><bsdf type=\"diffuse\"/></bsdf></shape>",
            "test.xml:3:19:",
            "opacity",
        ),
    ];
    for (body, place, word) in cases {
        let e = err(body);
        assert!(e.starts_with(place) && e.contains(word), "{e}");
    }
}

#[test]
fn coats_survive_the_field_file_and_change_the_image() {
    let path = data("plastic.xml");
    let scene = mitsuba::load_file(&path, &LoadOptions::default())
        .expect("loads")
        .scene;
    let build = |scene: &vlf::scene::Scene| {
        build_field_quietly(
            scene,
            "plastic",
            FieldParams { n: 48, m: 4 },
            &PropagationParams::default(),
        )
    };
    let field = build(&scene);
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("f.vlf");
    field.save(&file).expect("saves");
    let back = LightField::load(&file).expect("loads");
    assert_eq!(back.geometry.materials, field.geometry.materials);
    let settings = RenderSettings::default();
    let view = &field.views[0];
    let image = render(&field, view, &settings);
    assert_eq!(
        image.pixels,
        render(&back, &back.views[0], &settings).pixels
    );
    // Without its coat the same sphere is a different image: the coat is
    // what the eye reads.
    let mut bare = scene.clone();
    bare.objects.last_mut().unwrap().material.coat = Coat::None;
    bare.objects.last_mut().unwrap().material.ks = Vec3::ZERO;
    let plain = build(&bare);
    assert_ne!(
        render(&plain, &plain.views[0], &settings).pixels,
        image.pixels
    );
}

/// vlf's image of `scene` at n = 150, m = 10 (what scripts/materials_reference.py renders).
fn image_of(scene: &vlf::scene::Scene) -> vlf::image::Image {
    let field = build_field_quietly(
        scene,
        "sphere",
        FieldParams { n: 150, m: 10 },
        &PropagationParams::default(),
    );
    render(&field, &field.views[0], &RenderSettings::default())
}

#[test]
fn test_spheres_stay_close_to_mitsuba_and_closer_than_without_coats() {
    // Bounds over what was measured 2026-12-16 against the 2048-spp
    // references (docs/scenes.md): FLIP plastic 0.0298, Cu 0.0354, Au
    // 0.0411 (the diffuse sphere of the same box: 0.0277); without their
    // coats, as --approximate mapped them before, 0.0360, 0.0359, 0.0417.
    for (name, bound) in [
        ("plastic", 0.034),
        ("conductor_cu", 0.040),
        ("roughconductor_au", 0.046),
    ] {
        let reference =
            vlf::image::Image::load(&data(&format!("{name}_ref.exr"))).expect("reference");
        let scene = mitsuba::load_file(&data(&format!("{name}.xml")), &LoadOptions::default())
            .expect("loads")
            .scene;
        let m = vlf::metrics::compare(&reference, &image_of(&scene)).expect("same size");
        eprintln!("{name}: {m}");
        assert!(m.flip < bound && m.relmse < 0.0025, "{name}: {m}");
        // The mapping these materials had before their coats (under
        // --approximate): constant reflectances of normal incidence.
        let mut flat = scene.clone();
        let ball = &mut flat.objects.last_mut().expect("the sphere").material;
        let f0 = ball.specular_at(1.0);
        if let Coat::Dielectric(d) = ball.coat {
            ball.kd = ball.kd / (1.0 - d.fdr_ext()) * (Vec3::ONE - f0);
        }
        ball.ks = f0;
        ball.coat = Coat::None;
        let before = vlf::metrics::compare(&reference, &image_of(&flat)).expect("same size");
        eprintln!("{name} without its coat: {before}");
        assert!(
            m.flip < before.flip,
            "{name}: {m} against {before} without the coat"
        );
    }
}
