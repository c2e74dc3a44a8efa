//! Shading follows the shading normal as Mitsuba does: a smooth mesh whose
//! interpolated normal leans away from the eye is black there, lit where it
//! faces the eye.

use glam::Vec3;
use vlf::build::build_field_quietly;
use vlf::field::bvh::Bvh;
use vlf::field::FieldParams;
use vlf::propagate::PropagationParams;
use vlf::render::{render, RenderSettings};
use vlf::scene::{Material, Mesh, Object, Scene, Shape};

#[path = "common/meshes.rs"]
mod meshes;

#[test]
fn a_smooth_box_is_black_where_its_shading_normal_turns_from_the_eye() {
    let demo = vlf::mitsuba::demo_scene();
    let mut objects = demo.objects.clone();
    objects.push(Object {
        name: "crate".into(),
        shape: Shape::Mesh(meshes::shared_vertex_box(
            Vec3::new(0.0, -0.55, 0.1),
            0.35,
            0.785,
            0.0,
        )),
        material: Material::diffuse(Vec3::new(0.7, 0.6, 0.45)),
        two_sided: false,
    });
    let scene = Scene::new(objects, demo.views.clone()).expect("valid");
    let field = build_field_quietly(
        &scene,
        "test",
        FieldParams { n: 100, m: 8 },
        &PropagationParams::default(),
    );
    let mut view = field.views[0].clone();
    view.width = 160;
    view.height = 160;
    let image = render(&field, &view, &RenderSettings::default());
    let bvh = Bvh::from_primitives(&field.geometry.primitives);
    let crate_object = (scene.objects.len() - 1) as u32;
    let seen = vlf::render::first_surfaces(&field, &view, &RenderSettings::default())
        .expect("the interpolated eye");
    let camera = view.rays();
    let (mut dark_expected, mut lit_expected, mut wrong) = (0, 0, 0);
    let (mut lit_wrong, mut dark_wrong) = (0, 0);
    for y in 0..view.height {
        for x in 0..view.width {
            let (o, d) = camera.ray(x as f32 + 0.5, y as f32 + 0.5, glam::Vec2::ZERO);
            let Some(hit) = bvh.intersect(o, d, f32::INFINITY) else {
                continue;
            };
            // Where the eye sees the crate as ray casting does (its coverage
            // of silhouettes is tested in tests/coverage.rs).
            let eye = seen[(y * view.width + x) as usize];
            let eye_object = eye.map(|e| field.geometry.primitives[e.prim as usize].object);
            if hit.object != crate_object
                || eye_object != Some(crate_object)
                || hit.geometric_normal.dot(d) >= 0.0
            {
                continue;
            }
            let facing = -hit.shading_normal.dot(d);
            let pixel = image.pixels[(y * view.width + x) as usize].max_element();
            // Leave out the pixels near the turn (and the crate's outline).
            if facing < -0.05 {
                dark_expected += 1;
                wrong += (pixel > 0.0) as u32;
                dark_wrong += (pixel > 0.0) as u32;
            } else if facing > 0.05 {
                lit_expected += 1;
                wrong += (pixel <= 0.0) as u32;
                lit_wrong += (pixel <= 0.0) as u32;
            }
        }
    }
    eprintln!(
        "{dark_expected} pixels dark, {lit_expected} lit expected, {wrong} wrong \
         ({dark_wrong} lit, {lit_wrong} dark)"
    );
    assert!(dark_expected > 100, "the view shows too little of the turn");
    assert!(
        lit_expected > 1000,
        "the view shows too little of the crate"
    );
    assert!(
        wrong * 100 <= dark_expected + lit_expected,
        "{wrong} of {} pixels shaded on the wrong side of the shading normal",
        dark_expected + lit_expected
    );
}

/// A square of two triangles at y = 0 over x, z in [0, 1] x [-0.5, 0.5]
/// whose given vertex normals all lean `lean_deg` degrees from its face
/// towards +x.
fn leaning_square(lean_deg: f32) -> Mesh {
    let (s, c) = lean_deg.to_radians().sin_cos();
    let n = Vec3::new(s, c, 0.0);
    Mesh {
        positions: vec![
            Vec3::new(0.0, 0.0, -0.5),
            Vec3::new(1.0, 0.0, -0.5),
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::new(0.0, 0.0, 0.5),
        ],
        normals: Some(vec![n; 4]),
        // Facing +y.
        triangles: vec![[0, 3, 2], [0, 2, 1]],
    }
}

/// Irradiance at the middle of a wall beside a lit square whose shading
/// normals lean away from the wall: the directions from the square to the
/// wall lie above its face but below its shading normals, and (as in
/// Mitsuba) it sends the wall nothing, so the wall gets what it gets with
/// a black square. Leaning 0 degrees, the square's light reaches it.
#[test]
fn a_smooth_mesh_sends_no_light_below_its_shading_normal() {
    let wall_irradiance = |square: Material, lean: f32| {
        let objects = vec![
            Object {
                name: "square".into(),
                shape: Shape::Mesh(leaning_square(lean)),
                material: square,
                two_sided: false,
            },
            // Facing +x, beside the square's -x edge.
            Object {
                name: "wall".into(),
                shape: Shape::Rectangle {
                    origin: Vec3::new(-0.05, 0.0, -0.5),
                    edge_u: Vec3::new(0.0, 0.4, 0.0),
                    edge_v: Vec3::new(0.0, 0.0, 1.0),
                },
                material: Material::diffuse(Vec3::splat(0.5)),
                two_sided: false,
            },
            // Low on the +x side, facing -x: it lights the square from
            // directions both its face and its shading normals take in.
            Object {
                name: "light".into(),
                shape: Shape::Rectangle {
                    origin: Vec3::new(1.6, 0.05, -0.5),
                    edge_u: Vec3::new(0.0, 0.0, 1.0),
                    edge_v: Vec3::new(0.0, 0.5, 0.0),
                },
                material: Material {
                    emission: Vec3::splat(5.0),
                    ..Material::black()
                },
                two_sided: false,
            },
        ];
        let views = vlf::mitsuba::demo_scene().views.clone();
        let scene = Scene::new(objects, views).expect("valid");
        let field = build_field_quietly(
            &scene,
            "test",
            FieldParams { n: 80, m: 8 },
            &PropagationParams::default(),
        );
        let wall = field
            .geometry
            .primitives
            .iter()
            .position(|p| p.object == 1)
            .expect("the wall") as u32;
        vlf::render::interpolated_irradiance(&field, Vec3::new(-0.05, 0.15, 0.0), wall)
    };
    let white = Material::diffuse(Vec3::splat(0.9));
    let black = Material::diffuse(Vec3::ZERO);
    let direct = wall_irradiance(black, 80.0).x;
    let leaning = wall_irradiance(white, 80.0).x;
    let upright = wall_irradiance(white, 0.0).x;
    eprintln!(
        "wall irradiance: direct {direct}, beside a leaning square {leaning}, upright {upright}"
    );
    assert!(direct > 0.0, "the light reaches the wall");
    assert!(
        upright > 1.05 * direct,
        "an upright square's light reaches the wall ({upright} against {direct})"
    );
    assert!(
        (leaning - direct).abs() <= 0.01 * direct,
        "the leaning square sends the wall light below its shading normals \
         ({leaning} against {direct} without it)"
    );
}
