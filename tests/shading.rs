//! Shading follows the shading normal as Mitsuba does: a smooth mesh whose
//! interpolated normal leans away from the eye is black there, lit where it
//! faces the eye.

use glam::Vec3;
use vlf::build::build_field_quietly;
use vlf::bvh::Bvh;
use vlf::field::FieldParams;
use vlf::propagate::PropagationParams;
use vlf::render::{render, RenderSettings};
use vlf::scene::{Material, Mesh, Object, Scene, Shape};

/// A box of 8 shared vertices (no normals given, so smooth normals are
/// computed across its sharp edges, as Mitsuba does for such an OBJ),
/// turned about y so that two faces and the top face the demo's eye.
fn shared_vertex_box(center: Vec3, half: f32, turn: f32) -> Mesh {
    let (s, c) = turn.sin_cos();
    let positions: Vec<Vec3> = (0..8)
        .map(|i| {
            let p = Vec3::new(
                if i & 1 != 0 { half } else { -half },
                if i & 2 != 0 { half } else { -half },
                if i & 4 != 0 { half } else { -half },
            );
            center + Vec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z)
        })
        .collect();
    // Outward winding, two triangles a face.
    let faces = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let triangles = faces
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    let mut mesh = Mesh {
        positions,
        normals: None,
        triangles,
    };
    mesh.compute_smooth_normals();
    mesh
}

#[test]
fn a_smooth_box_is_black_where_its_shading_normal_turns_from_the_eye() {
    let demo = vlf::mitsuba::demo_scene();
    let mut objects = demo.objects.clone();
    objects.push(Object {
        name: "crate".into(),
        shape: Shape::Mesh(shared_vertex_box(Vec3::new(0.0, -0.55, 0.1), 0.35, 0.785)),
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
