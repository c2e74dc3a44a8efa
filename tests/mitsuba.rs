//! Tests of the Mitsuba 3 XML loader: the shared scenes (counts, bounds,
//! materials, views), the XML machinery (transforms, ref/id, defaults,
//! include), every error kind, the approximations, and a per-pixel
//! silhouette check of each scene's first view against the reference renders.

mod common;

use common::shared;
use glam::{Vec2, Vec3};
use std::path::{Path, PathBuf};
use vlf::image::Image;
use vlf::mitsuba::{self, LoadOptions, LoadedScene, MitsubaError};
use vlf::scene::{FovAxis, Scene, Shape};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mitsuba")
}

fn load_with(xml: &str, approximate: bool) -> Result<LoadedScene, MitsubaError> {
    mitsuba::load_str(
        xml,
        "test.xml",
        &data_dir(),
        &LoadOptions {
            approximate,
            ..LoadOptions::default()
        },
    )
}

fn load(xml: &str) -> Result<LoadedScene, MitsubaError> {
    load_with(xml, false)
}

/// Wraps elements in a `<scene>`; the body starts on line 2.
fn scene(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n{body}\n</scene>\n")
}

fn ok(xml: &str) -> Scene {
    match load(xml) {
        Ok(l) => l.scene,
        Err(e) => panic!("load failed: {e}"),
    }
}

fn err(xml: &str) -> String {
    match load(xml) {
        Ok(_) => panic!("expected an error for\n{xml}"),
        Err(e) => e.to_string(),
    }
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-4
}

fn assert_close(a: Vec3, b: Vec3) {
    assert!(close(a, b), "{a} != {b}");
}

fn rect_normal(shape: &Shape) -> Vec3 {
    match shape {
        Shape::Rectangle { edge_u, edge_v, .. } => edge_u.cross(*edge_v).normalize(),
        other => panic!("not a rectangle: {other:?}"),
    }
}

/// `../shared/scenes/NAME`, loaded; the test fails when it is missing.
#[track_caller]
fn shared_scene(name: &str) -> LoadedScene {
    let path = shared(&format!("scenes/{name}"));
    mitsuba::load_file(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

// ---------------------------------------------------------------- shared scenes

/// The five walls common to the paper scenes: floor, ceiling, back, left (red), right (green).
fn check_box_walls(s: &Scene) {
    let normals = [Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::X, Vec3::NEG_X];
    for (i, n) in normals.iter().enumerate() {
        assert_close(rect_normal(&s.objects[i].shape), *n);
        assert!(!s.objects[i].two_sided);
    }
    assert_close(s.objects[0].material.kd, Vec3::splat(0.7));
    assert_close(s.objects[3].material.kd, Vec3::new(0.63, 0.065, 0.05));
    let right = &s.objects[4].material;
    assert_close(right.kd, 0.375 * Vec3::new(0.32, 0.8, 0.32));
    assert_close(right.ks, Vec3::splat(0.5));
    assert_eq!(right.glossiness, 0.0);
}

#[test]
fn paper_a_front_loads() {
    let l = shared_scene("paper_a_front.xml");
    let s = &l.scene;
    assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    assert_eq!(s.objects.len(), 7);
    check_box_walls(s);
    let (lo, hi) = s.bounds();
    assert_close(lo, Vec3::splat(-1.0));
    assert_close(hi, Vec3::splat(1.0));
    let light = &s.objects[5];
    assert!(
        matches!(light.shape, Shape::Sphere { radius, center } if (radius - 0.12).abs() < 1e-6 && close(center, Vec3::new(0.0, 0.55, -0.7)))
    );
    assert_close(light.material.emission, Vec3::new(9.0, 8.3, 7.2));
    assert_close(light.material.kd, Vec3::ZERO);
    let ball = &s.objects[6].material;
    assert_close(ball.kd, 0.5 * Vec3::new(0.5, 0.5, 0.9));
    assert_close(ball.ks, Vec3::splat(0.45));
    assert_eq!(s.views.len(), 1);
    let v = &s.views[0];
    assert_eq!(v.name, "view0");
    assert_eq!((v.width, v.height), (300, 300));
    assert_eq!(v.fov_deg, 40.0);
    assert_eq!(v.fov_axis, FovAxis::X);
    assert_close(v.origin, Vec3::new(0.0, 0.0, 3.4));
    assert_close(v.forward, Vec3::NEG_Z);
    assert_close(v.up, Vec3::Y);
    assert_close(v.right(), Vec3::X);
    assert_eq!(v.aperture_radius, 0.0);
    assert!((v.focus_distance - 3.6).abs() < 1e-5);
}

#[test]
fn paper_a_inside_loads() {
    let l = shared_scene("paper_a_inside.xml");
    let s = &l.scene;
    assert_eq!(s.objects.len(), 7);
    check_box_walls(s);
    let v = &s.views[0];
    assert_eq!(v.fov_deg, 65.0);
    assert_eq!((v.width, v.height), (300, 300));
    assert_close(v.origin, Vec3::new(0.65, 0.35, 0.85));
    let target = Vec3::new(-0.3, -0.45, -0.6);
    assert_close(v.forward, (target - v.origin).normalize());
    assert!(v.up.y > 0.9 && v.up.dot(v.forward).abs() < 1e-5);
}

#[test]
fn meshes_lens_loads() {
    let l = shared_scene("meshes_lens.xml");
    let s = &l.scene;
    assert_eq!(s.objects.len(), 9);
    check_box_walls(s);
    assert_close(s.objects[5].material.emission, Vec3::new(12.0, 11.0, 9.5));
    let Shape::Mesh(block) = &s.objects[6].shape else {
        panic!("block is not a mesh")
    };
    assert_eq!(block.triangles.len(), 12);
    assert_eq!(block.positions.len(), 8);
    assert!(
        block.normals.is_some(),
        "OBJ without normals gets smooth normals"
    );
    assert_eq!(s.objects[6].name, "block.obj");
    assert_close(s.objects[6].material.kd, Vec3::new(0.6, 0.55, 0.4));
    let Shape::Mesh(ico) = &s.objects[7].shape else {
        panic!("icosphere is not a mesh")
    };
    assert!(ico.triangles.len() >= 20);
    let ico_m = &s.objects[7].material;
    assert_close(ico_m.kd, (1.0 - 0.888889) * Vec3::splat(0.9));
    assert_close(ico_m.ks, 0.888889 * Vec3::splat(0.9));
    let ball = &s.objects[8].material;
    assert_close(ball.kd, (1.0 - 0.411765) * Vec3::new(0.85, 0.34, 0.34));
    assert_close(ball.ks, 0.411765 * Vec3::splat(0.85));
    assert!((ball.glossiness - 0.1).abs() < 1e-6);
    let (lo, hi) = s.bounds();
    assert_close(lo, Vec3::splat(-1.0));
    assert_close(hi, Vec3::splat(1.0));
    let v = &s.views[0];
    assert_eq!(v.fov_deg, 45.0);
    assert_eq!((v.width, v.height), (300, 300));
    assert!((v.aperture_radius - 0.05).abs() < 1e-7);
    assert!((v.focus_distance - 2.9).abs() < 1e-6);
    assert_close(v.origin, Vec3::new(0.2, 0.1, 2.6));
}

#[test]
fn demo_is_paper_a_front() {
    let demo = mitsuba::demo_scene();
    assert_eq!(demo.objects.len(), 7);
    let path = shared("scenes/paper_a_front.xml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        text,
        mitsuba::DEMO_XML,
        "scenes/paper_a_front.xml differs from {}",
        path.display()
    );
    let shared = mitsuba::load_file(&path, &LoadOptions::default()).unwrap();
    assert_eq!(shared.scene, demo);
}

// ---------------------------------------------------------------- transforms

fn sphere_center(xml_transform: &str) -> (Vec3, f32) {
    let s = ok(&scene(&format!(
        "<shape type=\"sphere\"><transform name=\"to_world\">{xml_transform}</transform></shape>"
    )));
    match s.objects[0].shape {
        Shape::Sphere { center, radius } => (center, radius),
        _ => unreachable!(),
    }
}

#[test]
fn transform_elements_compose_left() {
    // Later elements left-multiply: translate, then scale.
    let (c, r) = sphere_center("<translate x=\"1\"/><scale value=\"2\"/>");
    assert_close(c, Vec3::new(2.0, 0.0, 0.0));
    assert!((r - 2.0).abs() < 1e-6);
    let (c, _) = sphere_center("<scale value=\"2\"/><translate x=\"1\"/>");
    assert_close(c, Vec3::new(1.0, 0.0, 0.0));
    let (c, _) = sphere_center("<translate value=\"1 2 3\"/><rotate y=\"1\" angle=\"90\"/>");
    assert_close(c, Vec3::new(3.0, 2.0, -1.0));
    let (c, _) = sphere_center("<matrix value=\"1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1\"/>");
    assert_close(c, Vec3::new(5.0, 6.0, 7.0));
}

#[test]
fn rotate_forms() {
    for rot in [
        "<rotate x=\"1\" angle=\"-90\"/>",
        "<rotate axis=\"1,0,0\" angle=\"-90\"/>",
        "<rotate value=\"1 0 0\" angle=\"-90\"/>",
    ] {
        let s = ok(&scene(&format!(
            "<shape type=\"rectangle\"><transform name=\"to_world\">{rot}</transform></shape>"
        )));
        assert_close(rect_normal(&s.objects[0].shape), Vec3::Y);
    }
}

#[test]
fn rectangle_corners_and_mirroring() {
    let s = ok(&scene(
        "<shape type=\"rectangle\"><transform name=\"to_world\"><scale x=\"2\" y=\"3\"/><translate z=\"1\"/></transform></shape>\n\
         <shape type=\"rectangle\"><transform name=\"to_world\"><scale x=\"-1\"/></transform></shape>\n\
         <shape type=\"rectangle\"><boolean name=\"flip_normals\" value=\"true\"/></shape>",
    ));
    let Shape::Rectangle {
        origin,
        edge_u,
        edge_v,
    } = s.objects[0].shape
    else {
        panic!()
    };
    assert_close(origin, Vec3::new(-2.0, -3.0, 1.0));
    assert_close(edge_u, Vec3::new(4.0, 0.0, 0.0));
    assert_close(edge_v, Vec3::new(0.0, 6.0, 0.0));
    // A mirror keeps the transformed normal M^-T z = +z.
    assert_close(rect_normal(&s.objects[1].shape), Vec3::Z);
    assert_close(rect_normal(&s.objects[2].shape), Vec3::NEG_Z);
}

#[test]
fn sphere_scale_rules() {
    let xml = scene("<shape type=\"sphere\"><transform name=\"to_world\"><scale x=\"1\" y=\"2\" z=\"3\"/></transform></shape>");
    let e = err(&xml);
    assert!(
        e.starts_with("test.xml:2:") && e.contains("non-uniform"),
        "{e}"
    );
    let l = load_with(&xml, true).unwrap();
    assert!(
        matches!(l.scene.objects[0].shape, Shape::Sphere { radius, .. } if (radius - 2.0).abs() < 1e-5)
    );
    assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
    assert!(
        l.warnings[0].starts_with("test.xml:2:"),
        "{}",
        l.warnings[0]
    );
}

#[test]
fn lookat_camera_conventions() {
    let s = ok(&scene(
        "<shape type=\"sphere\"/>\n\
         <sensor type=\"perspective\" id=\"cam\"><float name=\"fov\" value=\"30\"/>\
         <transform name=\"to_world\"><lookat origin=\"1,2,3\" target=\"1,2,0\" up=\"0,1,0\"/></transform></sensor>\n\
         <sensor type=\"perspective\"><transform name=\"to_world\"><rotate y=\"1\" angle=\"90\"/></transform>\
         <string name=\"fov_axis\" value=\"smaller\"/><float name=\"fov\" value=\"50\"/>\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"64\"/></film></sensor>\n\
         <sensor type=\"thinlens\"><float name=\"aperture_radius\" value=\"0.1\"/></sensor>",
    ));
    let v = &s.views[0];
    assert_eq!(v.name, "cam");
    assert_close(v.origin, Vec3::new(1.0, 2.0, 3.0));
    assert_close(v.forward, Vec3::NEG_Z);
    assert_close(v.up, Vec3::Y);
    assert_close(v.right(), Vec3::X);
    assert!((v.focus_distance - 3.0).abs() < 1e-6);
    assert_eq!((v.width, v.height), (768, 576));
    let v = &s.views[1];
    assert_eq!(v.name, "view1");
    // Mitsuba's camera looks along local +z, local +x is the image's left.
    assert_close(v.forward, Vec3::X);
    assert_close(v.right(), Vec3::Z);
    assert_eq!(v.fov_axis, FovAxis::Smaller);
    assert_eq!((v.width, v.height), (64, 576));
    let v = &s.views[2];
    assert_close(v.forward, Vec3::Z);
    assert!(
        (v.focus_distance - 1e4).abs() < 1.0,
        "thinlens focus defaults to far_clip"
    );
    // focal_length 50mm: about 46.8 degrees along the diagonal (the Mitsuba default).
    assert_eq!(v.fov_axis, FovAxis::Diagonal);
    assert!((v.fov_deg - 46.79).abs() < 0.05, "{}", v.fov_deg);
}

// ---------------------------------------------------------------- ref, default, include, meshes

#[test]
fn ref_and_id() {
    let s = ok(&scene(
        "<bsdf type=\"diffuse\" id=\"red\"><rgb name=\"reflectance\" value=\"0.8 0.1 0.1\"/></bsdf>\n\
         <bsdf type=\"twosided\" id=\"two\"><ref id=\"red\"/></bsdf>\n\
         <shape type=\"sphere\" id=\"ball\"><ref id=\"red\"/></shape>\n\
         <shape type=\"rectangle\"><ref name=\"bsdf\" id=\"two\"/></shape>\n\
         <ref id=\"ball\"/>",
    ));
    assert_eq!(s.objects.len(), 3);
    assert_eq!(s.objects[0].name, "ball");
    assert_close(s.objects[0].material.kd, Vec3::new(0.8, 0.1, 0.1));
    assert!(!s.objects[0].two_sided);
    assert!(s.objects[1].two_sided);
    assert_close(s.objects[1].material.kd, Vec3::new(0.8, 0.1, 0.1));
    assert_eq!(s.objects[2], s.objects[0]);
    let e = err(&scene("<shape type=\"sphere\"><ref id=\"nope\"/></shape>"));
    assert!(e.starts_with("test.xml:2:") && e.contains("nope"), "{e}");
    let e = err(&scene(
        "<bsdf type=\"diffuse\" id=\"a\"/>\n<bsdf type=\"diffuse\" id=\"a\"/>",
    ));
    assert!(
        e.starts_with("test.xml:3:") && e.contains("already used at test.xml:2:"),
        "{e}"
    );
}

#[test]
fn defaults_and_substitution() {
    let s = ok(&scene(
        "<default name=\"r\" value=\"0.25\"/>\n<default name=\"x\" value=\"1.5\"/>\n<default name=\"r\" value=\"9\"/>\n\
         <shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/><point name=\"center\" x=\"$x\" y=\"0\" z=\"0\"/></shape>",
    ));
    assert!(
        matches!(s.objects[0].shape, Shape::Sphere { radius, center } if radius == 0.25 && center.x == 1.5)
    );
    let e = err(&scene(
        "<shape type=\"sphere\">\n  <float name=\"radius\" value=\"$missing\"/></shape>",
    ));
    assert!(
        e.starts_with("test.xml:3:3:") && e.contains("$missing"),
        "{e}"
    );
}

#[test]
fn include_shares_defaults_and_ids() {
    let l = mitsuba::load_file(
        &data_dir().join("include_main.xml"),
        &LoadOptions::default(),
    )
    .unwrap();
    let s = &l.scene;
    assert_eq!(s.objects.len(), 2);
    assert_eq!(s.objects[0].name, "quad");
    assert_close(s.objects[0].material.kd, Vec3::splat(0.25));
    assert_close(s.objects[1].material.kd, Vec3::splat(0.25));
    let e = mitsuba::load_file(
        &data_dir().join("include_cycle_a.xml"),
        &LoadOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("include_cycle_b.xml:2:") && e.contains("includes itself"),
        "{e}"
    );
    let e = err(&scene("<include filename=\"no_such_file.xml\"/>"));
    assert!(
        e.starts_with("test.xml:2:1:") && e.contains("no_such_file.xml"),
        "{e}"
    );
}

#[test]
fn meshes_and_builtin_shapes() {
    let s = ok(&scene(
        "<shape type=\"obj\"><string name=\"filename\" value=\"quad.obj\"/></shape>\n\
         <shape type=\"obj\"><string name=\"filename\" value=\"quad.obj\"/><boolean name=\"face_normals\" value=\"true\"/>\
         <boolean name=\"flip_normals\" value=\"true\"/></shape>\n\
         <shape type=\"ply\"><string name=\"filename\" value=\"quad_normals.ply\"/>\
         <transform name=\"to_world\"><rotate x=\"1\" angle=\"-90\"/><translate y=\"2\"/></transform></shape>\n\
         <shape type=\"cube\"><transform name=\"to_world\"><scale value=\"0.5\"/></transform></shape>\n\
         <shape type=\"disk\"/>\n\
         <shape type=\"cylinder\"><float name=\"radius\" value=\"0.5\"/></shape>",
    ));
    let mesh = |i: usize| match &s.objects[i].shape {
        Shape::Mesh(m) => m.clone(),
        other => panic!("{other:?}"),
    };
    let tri_normal = |m: &vlf::scene::Mesh, t: usize| {
        let [a, b, c] = m.corners(t);
        (b - a).cross(c - a).normalize()
    };
    let quad = mesh(0);
    assert_eq!(quad.triangles.len(), 2);
    assert_close(tri_normal(&quad, 0), Vec3::Z);
    assert!(quad
        .normals
        .as_ref()
        .unwrap()
        .iter()
        .all(|n| close(*n, Vec3::Z)));
    let flipped = mesh(1);
    assert!(flipped.normals.is_none());
    assert_close(tri_normal(&flipped, 0), Vec3::NEG_Z);
    let ply = mesh(2);
    assert_eq!(ply.triangles.len(), 2);
    assert_close(tri_normal(&ply, 0), Vec3::Y);
    assert!(ply
        .normals
        .as_ref()
        .unwrap()
        .iter()
        .all(|n| close(*n, Vec3::Y)));
    assert!(ply.positions.iter().all(|p| (p.y - 2.0).abs() < 1e-5));
    let cube = mesh(3);
    assert_eq!(cube.triangles.len(), 12);
    let (lo, hi) = s.objects[3].shape.bounds();
    assert_close(lo, Vec3::splat(-0.5));
    assert_close(hi, Vec3::splat(0.5));
    for t in 0..12 {
        let [a, b, c] = cube.corners(t);
        assert!(
            tri_normal(&cube, t).dot((a + b + c) / 3.0) > 0.0,
            "cube faces outward"
        );
    }
    let disk = mesh(4);
    assert_eq!(disk.triangles.len(), 128);
    assert!((s.objects[4].shape.area() - std::f32::consts::PI).abs() < 0.01);
    assert!((0..128).all(|t| close(tri_normal(&disk, t), Vec3::Z)));
    let cyl = mesh(5);
    for t in 0..cyl.triangles.len() {
        let [a, b, c] = cyl.corners(t);
        let mid = (a + b + c) / 3.0;
        assert!(
            tri_normal(&cyl, t).dot(Vec3::new(mid.x, mid.y, 0.0)) > 0.0,
            "cylinder faces outward"
        );
    }
    let (lo, hi) = s.objects[5].shape.bounds();
    assert!((lo.z).abs() < 1e-6 && (hi.z - 1.0).abs() < 1e-6 && (hi.x - 0.5).abs() < 1e-3);
}

// ---------------------------------------------------------------- materials

#[test]
fn bsdf_mapping() {
    let s = ok(&scene(
        "<shape type=\"sphere\"/>\n\
         <shape type=\"sphere\"><bsdf type=\"diffuse\"/></shape>\n\
         <shape type=\"sphere\"><bsdf type=\"conductor\"/></shape>\n\
         <shape type=\"sphere\"><bsdf type=\"roughconductor\"><string name=\"material\" value=\"none\"/><rgb name=\"specular_reflectance\" value=\"0.5\"/></bsdf></shape>\n\
         <shape type=\"sphere\"><bsdf type=\"blendbsdf\"><float name=\"weight\" value=\"0.25\"/>\
            <bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.8\"/></bsdf>\
            <bsdf type=\"roughconductor\"><float name=\"alpha\" value=\"0.3\"/></bsdf></bsdf></shape>\n\
         <shape type=\"sphere\"><bsdf type=\"twosided\"><bsdf type=\"diffuse\"><spectrum name=\"reflectance\" value=\"0.3\"/></bsdf></bsdf>\
            <emitter type=\"area\"/></shape>",
    ));
    let m = |i: usize| s.objects[i].material;
    assert_eq!(m(0), vlf::scene::Material::default());
    assert_close(m(1).kd, Vec3::splat(0.5));
    assert_close(m(2).ks, Vec3::ONE);
    assert_close(m(2).kd, Vec3::ZERO);
    assert_close(m(3).ks, Vec3::splat(0.5));
    assert!((m(3).glossiness - 0.1).abs() < 1e-7);
    assert_close(m(4).kd, Vec3::splat(0.6));
    assert_close(m(4).ks, Vec3::splat(0.25));
    assert!((m(4).glossiness - 0.3).abs() < 1e-7);
    assert!(s.objects[5].two_sided);
    assert_close(m(5).kd, Vec3::splat(0.3));
    assert_close(m(5).emission, Vec3::ONE);
}

#[test]
fn anisotropic_roughness_is_averaged_with_warning() {
    let l = load(&scene(
        "<shape type=\"sphere\"><bsdf type=\"roughconductor\"><float name=\"alpha_u\" value=\"0.1\"/><float name=\"alpha_v\" value=\"0.3\"/></bsdf></shape>",
    ))
    .unwrap();
    assert!((l.scene.objects[0].material.glossiness - 0.2).abs() < 1e-6);
    assert_eq!(l.warnings.len(), 1);
    assert!(
        l.warnings[0].starts_with("test.xml:2:"),
        "{}",
        l.warnings[0]
    );
}

#[test]
fn unrepresentable_is_refused_then_approximated() {
    let cases = [
        // A mask of textured opacity (a constant one is read: tests/materials.rs).
        ("<shape type=\"sphere\"><bsdf type=\"mask\"><texture type=\"checkerboard\" name=\"opacity\"/><bsdf type=\"diffuse\"/></bsdf></shape>", "opacity"),
        ("<shape type=\"sphere\"><bsdf type=\"roughdielectric\"/></shape>", "roughdielectric"),
        ("<shape type=\"sphere\"><bsdf type=\"bumpmap\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.3\"/></bsdf></bsdf></shape>", "bump"),
        // bitmap and checkerboard reflectances are read (tests/textures.rs);
        // other texture plugins, and textures where vlf reads one colour, are not.
        ("<shape type=\"sphere\"><bsdf type=\"diffuse\"><texture type=\"mesh_attribute\" name=\"reflectance\"/></bsdf></shape>", "texture"),
        ("<shape type=\"sphere\"><emitter type=\"area\"><texture type=\"checkerboard\" name=\"radiance\"/></emitter></shape>", "texture"),
        ("<shape type=\"sphere\"><bsdf type=\"weird\"/></shape>", "weird"),
        ("<shape type=\"sphere\"/>\n<emitter type=\"sunsky\"/>", "sunsky"),
        ("<shape type=\"sphere\"/>\n<sensor type=\"orthographic\"/>", "orthographic"),
        ("<shape type=\"shapegroup\"/>\n<shape type=\"sphere\"/>", "shapegroup"),
    ];
    for (body, word) in cases {
        let xml = scene(body);
        let e = err(&xml);
        assert!(
            e.starts_with("test.xml:") && e.contains(word) && e.contains("approximate"),
            "{e}"
        );
        let l = load_with(&xml, true).unwrap_or_else(|e| panic!("{body}: {e}"));
        assert!(
            l.warnings
                .iter()
                .any(|w| w.starts_with("test.xml:") && w.contains("approximated")),
            "{body}: {:?}",
            l.warnings
        );
        assert_eq!(l.scene.objects.len(), 1);
    }
    let l = load_with(&scene(cases[0].0), true).unwrap();
    assert_close(l.scene.objects[0].material.kd, Vec3::splat(0.5));
    let l = load_with(&scene(cases[1].0), true).unwrap();
    assert_close(l.scene.objects[0].material.kd, Vec3::ZERO);
    // Rough glass is read as smooth glass of its index.
    assert!(matches!(
        l.scene.objects[0].material.coat,
        vlf::scene::Coat::Glass(_)
    ));
    let l = load_with(&scene(cases[2].0), true).unwrap();
    assert_close(l.scene.objects[0].material.kd, Vec3::splat(0.3));
    let l = load_with(&scene(cases[3].0), true).unwrap();
    assert_close(l.scene.objects[0].material.kd, Vec3::splat(0.5));
    let l = load_with(&scene(cases[4].0), true).unwrap();
    assert_close(l.scene.objects[0].material.emission, Vec3::splat(0.3));
}

// ---------------------------------------------------------------- errors

#[test]
fn malformed_xml_names_place() {
    let e = err("<scene version=\"3.0.0\">\n  <shape type=\"sphere\">\n</scene>\n");
    assert!(
        e.starts_with("test.xml:3:") && e.contains("malformed XML"),
        "{e}"
    );
    let e = err("<scene version=\"3.0.0\">\n  <shape type=\"sphere\"/>\n  <bogus/>\n</scene>\n");
    assert!(e.starts_with("test.xml:3:3:") && e.contains("bogus"), "{e}");
    let e = mitsuba::load_file(
        &data_dir().join("does_not_exist.xml"),
        &LoadOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("does_not_exist.xml") && e.contains("cannot read"),
        "{e}"
    );
}

#[test]
fn mesh_file_errors_name_both_files() {
    for (ty, file, what) in [
        ("obj", "missing.obj", "cannot open"),
        ("obj", "bad_index.obj", "out of bounds"),
        ("ply", "bad_index.ply", "vertex 5"),
        ("obj", "nan_vertex.obj", "not finite"),
        ("obj", "degenerate.obj", "degenerate"),
        ("ply", "missing.ply", "cannot open"),
    ] {
        let xml = scene(&format!(
            "<shape type=\"{ty}\">\n    <string name=\"filename\" value=\"{file}\"/>\n</shape>"
        ));
        let e = err(&xml);
        assert!(
            e.starts_with("test.xml:3:5:") && e.contains(file) && e.contains(what),
            "{e}"
        );
    }
    let l = load_with(
        &scene("<shape type=\"obj\"><string name=\"filename\" value=\"degenerate.obj\"/></shape>"),
        true,
    )
    .unwrap();
    assert!(matches!(&l.scene.objects[0].shape, Shape::Mesh(m) if m.triangles.len() == 1));
    assert_eq!(l.warnings.len(), 1);
}

#[test]
fn out_of_range_values_name_place() {
    let cases = [
        ("<shape type=\"sphere\"><float name=\"radius\" value=\"-1\"/></shape>", "test.xml:2:22:", "radius"),
        (
            "<shape type=\"sphere\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"1.5, 0, 0\"/></bsdf></shape>",
            "test.xml:2:43:",
            "reflectance",
        ),
        (
            "<shape type=\"sphere\"><emitter type=\"area\"><rgb name=\"radiance\" value=\"-1\"/></emitter></shape>",
            "test.xml:2:",
            ">= 0",
        ),
        ("<shape type=\"sphere\"/><sensor type=\"perspective\"><float name=\"fov\" value=\"180\"/></sensor>", "test.xml:2:", "fov"),
        ("<shape type=\"sphere\"/><sensor type=\"perspective\"><float name=\"fov\" value=\"0\"/></sensor>", "test.xml:2:", "fov"),
        (
            "<shape type=\"sphere\"/><sensor type=\"perspective\"><film type=\"hdrfilm\"><integer name=\"width\" value=\"0\"/></film></sensor>",
            "test.xml:2:",
            "width",
        ),
        ("<shape type=\"sphere\"/><sensor type=\"thinlens\"/>", "test.xml:2:", "aperture_radius"),
        (
            "<shape type=\"sphere\"/><sensor type=\"perspective\"><string name=\"fov_axis\" value=\"z\"/></sensor>",
            "test.xml:2:",
            "fov_axis",
        ),
        (
            "<shape type=\"sphere\"><float name=\"radius\" value=\"abc\"/></shape>",
            "test.xml:2:",
            "not a number",
        ),
        (
            "<shape type=\"sphere\"><bsdf type=\"roughconductor\"><float name=\"alpha\" value=\"2\"/></bsdf></shape>",
            "test.xml:2:",
            "alpha",
        ),
        (
            "<shape type=\"rectangle\"><transform name=\"to_world\"><scale z=\"0\"/></transform></shape>",
            "test.xml:2:",
            "scale",
        ),
        (
            "<shape type=\"sphere\"><transform name=\"to_world\"><lookat origin=\"0,0,0\" target=\"0,1,0\"/></transform></shape>",
            "test.xml:2:",
            "parallel",
        ),
        ("<shape type=\"sphere\"><float name=\"radius\" value=\"1\"/><float name=\"radius\" value=\"2\"/></shape>", "test.xml:2:", "twice"),
        ("<shape type=\"sphere\"><integer name=\"radius\" value=\"1.5\"/></shape>", "test.xml:2:", "integer"),
        ("<shape type=\"sphere\"><string name=\"radius\" value=\"1\"/></shape>", "test.xml:2:", "float"),
        ("<emitter type=\"area\"/>", "test.xml:2:1:", "inside a <shape>"),
    ];
    for (body, place, word) in cases {
        let e = err(&scene(body));
        assert!(
            e.starts_with(place) && e.contains(word),
            "expected {place} ... {word}, got: {e}"
        );
    }
}

#[test]
fn scene_validation_maps_to_element() {
    // A radius that overflows to infinity passes the XML checks but not Scene::new.
    let e = err(&scene(
        "<shape type=\"sphere\"/>\n<shape type=\"sphere\"><float name=\"radius\" value=\"3e38\"/>\
         <transform name=\"to_world\"><scale value=\"10\"/></transform></shape>",
    ));
    assert!(
        e.starts_with("test.xml:3:1:") && e.contains("radius") && e.contains("object 1"),
        "{e}"
    );
    let e = err(&scene("<sensor type=\"perspective\"/>"));
    assert!(
        e.starts_with("test.xml:1:1:") && e.contains("no objects"),
        "{e}"
    );
}

// ---------------------------------------------------------------- silhouettes against the references

/// Triangles per bounding box in [`run_boxes`].
const MESH_RUN: usize = 64;

/// Per object, the bounding boxes of its mesh's runs of [`MESH_RUN`]
/// consecutive triangles (neighbours in a mesh file); empty for others.
fn run_boxes(scene: &Scene) -> Vec<Vec<(Vec3, Vec3)>> {
    let boxes = |m: &vlf::scene::Mesh| {
        (0..m.triangles.len())
            .step_by(MESH_RUN)
            .map(|start| {
                (start..(start + MESH_RUN).min(m.triangles.len()))
                    .flat_map(|t| m.corners(t))
                    .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
                        (lo.min(p), hi.max(p))
                    })
            })
            .collect()
    };
    scene
        .objects
        .iter()
        .map(|obj| match &obj.shape {
            Shape::Mesh(m) => boxes(m),
            _ => Vec::new(),
        })
        .collect()
}

/// First hit along a ray: the object index. A mesh's triangles are met by
/// brute force, but for the runs whose box (`boxes`, from [`run_boxes`])
/// the ray misses.
fn first_hit(scene: &Scene, boxes: &[Vec<(Vec3, Vec3)>], o: Vec3, d: Vec3) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    let mut consider = |i: usize, t: f32| {
        if t > 1e-4 && best.is_none_or(|(_, b)| t < b) {
            best = Some((i, t));
        }
    };
    let triangle = |a: Vec3, b: Vec3, c: Vec3| -> Option<f32> {
        let (e1, e2) = (b - a, c - a);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 {
            return None;
        }
        let s = o - a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        if u < 0.0 || v < 0.0 || u + v > 1.0 {
            return None;
        }
        Some(e2.dot(q) / det)
    };
    for (i, obj) in scene.objects.iter().enumerate() {
        match &obj.shape {
            Shape::Sphere { center, radius } => {
                let oc = o - *center;
                let b = oc.dot(d);
                let disc = b * b - (oc.length_squared() - radius * radius);
                if disc >= 0.0 {
                    let r = disc.sqrt();
                    for t in [-b - r, -b + r] {
                        consider(i, t);
                    }
                }
            }
            Shape::Rectangle {
                origin,
                edge_u,
                edge_v,
            } => {
                let n = edge_u.cross(*edge_v);
                let denom = n.dot(d);
                if denom.abs() > 1e-12 {
                    let t = n.dot(*origin - o) / denom;
                    let p = o + d * t - *origin;
                    let s = p.dot(*edge_u) / edge_u.length_squared();
                    let r = p.dot(*edge_v) / edge_v.length_squared();
                    if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&r) {
                        consider(i, t);
                    }
                }
            }
            Shape::Mesh(m) => {
                for (run, &(lo, hi)) in boxes[i].iter().enumerate() {
                    // (A slab test, a little widened for rounding.)
                    let (t0, t1) = ((lo - 1e-4 - o) / d, (hi + 1e-4 - o) / d);
                    let (near, far) = (t0.min(t1).max_element(), t0.max(t1).min_element());
                    if near > far || far < 0.0 {
                        continue;
                    }
                    let start = run * MESH_RUN;
                    for t in start..(start + MESH_RUN).min(m.triangles.len()) {
                        let [a, b, c] = m.corners(t);
                        if let Some(dist) = triangle(a, b, c) {
                            consider(i, dist);
                        }
                    }
                }
            }
        }
    }
    best.map(|(i, _)| i)
}

#[test]
fn silhouettes_match_references() {
    let scenes_dir = shared("scenes");
    let mut xmls: Vec<PathBuf> = std::fs::read_dir(&scenes_dir)
        .unwrap_or_else(|e| panic!("{}: {e}", scenes_dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    xmls.sort();
    // The six public scenes, each with its reference.
    assert!(
        xmls.len() >= 6,
        "only {} scenes in {}",
        xmls.len(),
        scenes_dir.display()
    );
    for xml in xmls {
        let stem = xml.file_stem().unwrap().to_string_lossy().to_string();
        let ref_path = shared(&format!("refs/{stem}.exr"));
        let scene = mitsuba::load_file(&xml, &LoadOptions::default())
            .unwrap()
            .scene;
        let reference = Image::load(&ref_path).unwrap();
        let view = &scene.views[0];
        assert_eq!(
            (reference.width, reference.height),
            (view.width, view.height),
            "{stem}"
        );
        let lens = view.aperture_radius > 0.0;
        let boxes = run_boxes(&scene);
        // (agree, total) for: escapes to the background; hits an emitter; red wall redder than green and vice versa.
        let (mut bg_agree, mut em_agree, mut em_pixels, mut em_hits) =
            (0usize, 0usize, 0usize, 0usize);
        let (mut wall_agree, mut wall_total) = (0usize, 0usize);
        // Control: the same check against the left-right mirrored reference must fail.
        let (mut mirrored_agree, mut em_mirrored) = (0usize, 0usize);
        let n = (view.width * view.height) as usize;
        for y in 0..view.height {
            for x in 0..view.width {
                let (o, d) = view.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO);
                let hit = first_hit(&scene, &boxes, o, d);
                let px = reference.get(x, y);
                let escaped = hit.is_none();
                bg_agree += usize::from(escaped == (px == Vec3::ZERO));
                let emitter = hit.is_some_and(|i| scene.objects[i].material.is_emitter());
                let bright = px.min_element() > 3.0;
                em_agree += usize::from(emitter == bright);
                em_pixels += usize::from(bright);
                em_hits += usize::from(emitter);
                let mirrored_px = reference.get(view.width - 1 - x, y);
                em_mirrored += usize::from(emitter && mirrored_px.min_element() > 3.0);
                if let Some(i) = hit {
                    let kd = scene.objects[i].material.kd;
                    if (kd.x - kd.y).abs() > 0.15 && !scene.objects[i].material.is_emitter() {
                        wall_total += 1;
                        wall_agree += usize::from((px.x > px.y) == (kd.x > kd.y));
                        let mirrored = reference.get(view.width - 1 - x, y);
                        mirrored_agree += usize::from((mirrored.x > mirrored.y) == (kd.x > kd.y));
                    }
                }
            }
        }
        let frac = |a: usize| a as f64 / n as f64;
        eprintln!(
            "{stem}: background agreement {:.4}, emitter agreement {:.4} ({em_hits} ray hits, {em_pixels} bright pixels), \
             colour agreement {wall_agree}/{wall_total} (mirrored: {mirrored_agree}, mirrored light overlap {em_mirrored})",
            frac(bg_agree),
            frac(em_agree),
        );
        let threshold = if lens { 0.93 } else { 0.97 };
        assert!(
            frac(bg_agree) >= threshold,
            "{stem}: background mask agreement {}",
            frac(bg_agree)
        );
        assert!(
            frac(em_agree) >= threshold,
            "{stem}: emitter mask agreement {}",
            frac(em_agree)
        );
        // Where the light is in view (a closed room's view may hold only its
        // reflections), the reference shows it there, at about the same size.
        let light_in_view = em_hits > 20;
        if light_in_view {
            assert!(
                em_hits > 20 && em_pixels > 20,
                "{stem}: the light should be visible in both ({em_hits} ray hits, {em_pixels} bright pixels)"
            );
            let overlap = em_hits.min(em_pixels) as f64 / em_hits.max(em_pixels) as f64;
            assert!(
                overlap > if lens { 0.6 } else { 0.8 },
                "{stem}: light size {em_hits} vs {em_pixels}"
            );
        }
        assert!(
            (mirrored_agree as f64) < 0.6 * wall_total as f64
                || (light_in_view && (em_mirrored as f64) < 0.5 * em_hits as f64),
            "{stem}: the mirror-image control agrees too well (colour {mirrored_agree}/{wall_total}, light {em_mirrored}/{em_hits})"
        );
        assert!(
            wall_total > 1000 && wall_agree as f64 >= 0.9 * wall_total as f64,
            "{stem}: left/right colour {wall_agree}/{wall_total}"
        );
    }
}

#[test]
fn camera_and_emitter_corner_cases() {
    assert!(!LoadOptions::default().approximate);
    for (tf, word) in [
        ("<scale x=\"-1\"/>", "mirroring"),
        ("<scale value=\"2\"/>", "scale"),
    ] {
        let xml = scene(&format!(
            "<shape type=\"sphere\"/>\n<sensor type=\"perspective\"><transform name=\"to_world\">{tf}</transform></sensor>"
        ));
        let e = err(&xml);
        assert!(e.starts_with("test.xml:3:") && e.contains(word), "{e}");
        let l = load_with(&xml, true).unwrap();
        assert_eq!(l.warnings.len(), 1, "{:?}", l.warnings);
        let v = &l.scene.views[0];
        assert!((v.forward.length() - 1.0).abs() < 1e-5 && (v.up.length() - 1.0).abs() < 1e-5);
    }
    let xml = scene(
        "<shape type=\"rectangle\"><bsdf type=\"twosided\"><bsdf type=\"diffuse\"/></bsdf>\
         <emitter type=\"area\"><rgb name=\"radiance\" value=\"2\"/></emitter></shape>",
    );
    let e = err(&xml);
    assert!(
        e.starts_with("test.xml:2:1:") && e.contains("two-sided emitter"),
        "{e}"
    );
    let l = load_with(&xml, true).unwrap();
    assert!(
        l.scene.objects[0].two_sided && l.scene.objects[0].material.emission == Vec3::splat(2.0)
    );
    // Mitsuba 0.x files use camelCase property names.
    let s = ok("<scene version=\"0.6.0\">\n<shape type=\"sphere\"><transform name=\"toWorld\"><translate x=\"3\"/></transform></shape>\n</scene>");
    assert!(matches!(s.objects[0].shape, Shape::Sphere { center, .. } if center.x == 3.0));
    // Unknown properties are reported, not silently dropped.
    let l = load(&scene(
        "<shape type=\"sphere\"><float name=\"wobble\" value=\"1\"/></shape>",
    ))
    .unwrap();
    assert!(
        l.warnings.len() == 1
            && l.warnings[0].contains("wobble")
            && l.warnings[0].starts_with("test.xml:2:22:")
    );
}

#[test]
fn malformed_mesh_files_error_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str); 9] = [
        ("obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        ("obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -5 1 2\n"),
        ("obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        ("obj", "v 0 0 0\nf 1\n"),
        ("obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n"),
        ("obj", "# nothing\n"),
        ("ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n"),
        ("ply", "not a ply file\n"),
        ("ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n"),
    ];
    for (i, (ty, text)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("m{i}.{ty}"));
        std::fs::write(&file, text).unwrap();
        let xml = scene(&format!(
            "<shape type=\"{ty}\"><string name=\"filename\" value=\"m{i}.{ty}\"/></shape>"
        ));
        match mitsuba::load_str(&xml, "test.xml", dir.path(), &LoadOptions::default()) {
            Ok(l) => panic!("case {i} loaded: {:?}", l.scene.objects[0].shape),
            Err(e) => {
                let e = e.to_string();
                assert!(
                    e.starts_with("test.xml:2:") && e.contains(&format!("m{i}.{ty}")),
                    "{e}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------- -D, integrator

fn load_defined(xml: &str, defines: &[(&str, &str)]) -> Result<LoadedScene, MitsubaError> {
    let options = LoadOptions {
        defines: defines
            .iter()
            .map(|(n, v)| (n.to_string(), v.to_string()))
            .collect(),
        ..LoadOptions::default()
    };
    mitsuba::load_str(xml, "test.xml", &data_dir(), &options)
}

#[test]
fn command_line_parameters_override_defaults() {
    let xml = scene(
        "<default name=\"r\" value=\"0.25\"/>\n\
         <shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/><point name=\"center\" x=\"$x\" y=\"0\" z=\"0\"/></shape>",
    );
    // $x has no default: without -D the scene cannot load, with it it does.
    assert!(err(&xml).contains("$x"));
    let s = load_defined(&xml, &[("x", "2"), ("r", "0.5")])
        .unwrap()
        .scene;
    assert!(
        matches!(s.objects[0].shape, Shape::Sphere { radius, center } if radius == 0.5 && center.x == 2.0)
    );
    // A parameter used where vlf reads nothing (a sampler's count) is used.
    let sampled = scene(
        "<shape type=\"sphere\"/>\n<sensor type=\"perspective\"><sampler type=\"independent\">\
         <integer name=\"sample_count\" value=\"$spp\"/></sampler></sensor>",
    );
    assert!(load_defined(&sampled, &[("spp", "16")]).is_ok());
    // The last of a name wins, as the command line reads.
    let s = load_defined(&xml, &[("x", "2"), ("x", "3")]).unwrap().scene;
    assert!(matches!(s.objects[0].shape, Shape::Sphere { center, .. } if center.x == 3.0));
    // A parameter nothing uses is refused (Mitsuba: "Found unused parameters").
    let e = load_defined(&xml, &[("x", "2"), ("rr", "1")])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("test.xml:") && e.contains("-D rr=1 is not used"),
        "{e}"
    );
    // Parameters reach included files, and win over their defaults there.
    let l = mitsuba::load_file(
        &data_dir().join("include_main.xml"),
        &LoadOptions {
            defines: vec![("reflect".into(), "0.5".into())],
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert!(l
        .scene
        .objects
        .iter()
        .all(|o| o.material.kd == Vec3::splat(0.5)));
}

#[test]
fn integrator_max_depth_is_read() {
    let depth = |integrator: &str| {
        load_with(
            &scene(&format!("{integrator}\n<shape type=\"sphere\"/>")),
            false,
        )
        .map(|l| l.max_depth)
    };
    assert_eq!(depth("").unwrap(), None);
    assert_eq!(depth("<integrator type=\"path\"/>").unwrap(), None);
    assert_eq!(
        depth("<integrator type=\"path\"><integer name=\"max_depth\" value=\"-1\"/></integrator>")
            .unwrap(),
        None
    );
    assert_eq!(
        depth("<integrator type=\"path\"><integer name=\"max_depth\" value=\"3\"/><integer name=\"rr_depth\" value=\"5\"/></integrator>")
            .unwrap(),
        Some(3)
    );
    assert_eq!(
        depth(
            "<integrator type=\"volpath\"><integer name=\"max_depth\" value=\"1\"/></integrator>"
        )
        .unwrap(),
        Some(1)
    );
    assert_eq!(depth("<integrator type=\"direct\"/>").unwrap(), Some(2));
    let e = depth(
        "<integrator type=\"path\">\n  <integer name=\"max_depth\" value=\"-4\"/></integrator>",
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("test.xml:3:3:") && e.contains("-4"), "{e}");
    let e = depth("<integrator type=\"path\"/><integrator type=\"path\"/>")
        .unwrap_err()
        .to_string();
    assert!(e.contains("one <integrator>"), "{e}");
    // What vlf cannot do is refused, and approximated on request.
    for (integrator, word, approximated) in [
        (
            "<integrator type=\"path\"><integer name=\"max_depth\" value=\"0\"/></integrator>",
            "max_depth 0",
            Some(1),
        ),
        (
            "<integrator type=\"aov\"><string name=\"aovs\" value=\"dd.y:depth\"/></integrator>",
            "'aov' integrator",
            None,
        ),
    ] {
        let xml = scene(&format!("{integrator}\n<shape type=\"sphere\"/>"));
        let e = err(&xml);
        assert!(e.starts_with("test.xml:2:") && e.contains(word), "{e}");
        let l = load_with(&xml, true).unwrap();
        assert_eq!(l.max_depth, approximated, "{integrator}");
        assert!(l
            .warnings
            .iter()
            .any(|w| w.contains(word) && w.contains("approximated by")));
    }
}

#[test]
fn approximations_are_one_line_each_and_refusals_name_the_plugin() {
    let xml = scene(
        "<shape type=\"sphere\"><bsdf type=\"null\"/></shape>\n\
         <shape type=\"sphere\"><bsdf type=\"roughdielectric\"/></shape>\n\
         <emitter type=\"sunsky\"/>",
    );
    let e = err(&xml);
    assert!(
        e.starts_with("test.xml:2:22:") && e.contains("<bsdf type=\"null\">"),
        "{e}"
    );
    let l = load_with(&xml, true).unwrap();
    let approximations: Vec<&String> = l
        .warnings
        .iter()
        .filter(|w| w.contains("approximated by"))
        .collect();
    assert_eq!(approximations.len(), 3, "{:?}", l.warnings);
    for (w, (place, what)) in approximations.iter().zip([
        ("test.xml:2:22:", "<bsdf type=\"null\">"),
        ("test.xml:3:22:", "<bsdf type=\"roughdielectric\">"),
        ("test.xml:4:1:", "<emitter type=\"sunsky\">"),
    ]) {
        assert!(
            w.starts_with(place) && w.contains(what) && !w.contains('\n'),
            "{w}"
        );
    }
}

#[test]
fn film_size_and_reconstruction_filters() {
    let with_filter = |filter: &str| {
        scene(&format!(
            "<shape type=\"sphere\"/>\n<sensor type=\"perspective\"><film type=\"hdrfilm\">\
             <integer name=\"width\" value=\"120\"/><integer name=\"height\" value=\"80\"/>\n  {filter}</film></sensor>"
        ))
    };
    // The film's size is the view's (what `vlf render --view` renders).
    let l = load(&with_filter("<rfilter type=\"box\"/>")).unwrap();
    assert_eq!((l.scene.views[0].width, l.scene.views[0].height), (120, 80));
    assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    // Wider filters are read as vlf's box, with a warning that says so.
    for (filter, word) in [
        (
            "<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"0.25\"/></rfilter>",
            "standard deviation 0.25",
        ),
        ("<rfilter type=\"tent\"/>", "tent of radius 1"),
        ("<rfilter type=\"mitchell\"/>", "cubic"),
        (
            "<rfilter type=\"lanczos\"><integer name=\"lobes\" value=\"2\"/></rfilter>",
            "2 lobes",
        ),
    ] {
        let l = load(&with_filter(filter)).unwrap();
        assert!(
            l.warnings.len() == 1
                && l.warnings[0].starts_with("test.xml:4:3:")
                && l.warnings[0].contains(word)
                && l.warnings[0].contains("box"),
            "{filter}: {:?}",
            l.warnings
        );
    }
    for (filter, word) in [
        (
            "<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"-1\"/></rfilter>",
            "must be positive",
        ),
        ("<rfilter type=\"sinc\"/>", "unknown rfilter 'sinc'"),
        (
            "<rfilter type=\"box\"/><rfilter type=\"box\"/>",
            "more than one <rfilter>",
        ),
    ] {
        let e = err(&with_filter(filter));
        assert!(
            e.starts_with("test.xml:4:") && e.contains(word),
            "{filter}: {e}"
        );
    }
}
