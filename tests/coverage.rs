//! The default eye sees what exact ray casting sees: on meshes much denser
//! than the field's cells, the first surface at each pixel agrees with the
//! BVH over the same primitives.

use glam::Vec3;
use vlf::build::build_field_quietly;
use vlf::bvh::Bvh;
use vlf::coverage::coverage;
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::propagate::PropagationParams;
use vlf::render::RenderSettings;
use vlf::scene::{Material, Mesh, Object, Scene, Shape};

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    build_field_quietly(
        scene,
        "test",
        FieldParams { n, m },
        &PropagationParams::default(),
    )
}

/// A torus of `rings x segments` quads (two triangles each), major radius
/// `big`, minor `small`, around the y axis at `center`, with shared
/// vertices and no normals.
fn torus(center: Vec3, big: f32, small: f32, rings: u32, segments: u32) -> Mesh {
    let tau = std::f32::consts::TAU;
    let mut positions = Vec::new();
    for i in 0..rings {
        let a = tau * i as f32 / rings as f32;
        for j in 0..segments {
            let b = tau * j as f32 / segments as f32;
            let r = big + small * b.cos();
            positions.push(center + Vec3::new(r * a.cos(), small * b.sin(), r * a.sin()));
        }
    }
    let index = |i: u32, j: u32| (i % rings) * segments + (j % segments);
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (p, q, r, s) = (
                index(i, j),
                index(i + 1, j),
                index(i + 1, j + 1),
                index(i, j + 1),
            );
            // Outward winding.
            triangles.push([p, s, r]);
            triangles.push([p, r, q]);
        }
    }
    let mut mesh = Mesh {
        positions,
        normals: None,
        triangles,
    };
    mesh.compute_smooth_normals();
    mesh
}

/// The demo box with a dense torus in it, seen by the demo's view.
fn dense_mesh_scene(rings: u32, segments: u32) -> Scene {
    let demo = vlf::mitsuba::demo_scene();
    let mut objects = demo.objects.clone();
    objects.push(Object {
        name: "torus".into(),
        shape: Shape::Mesh(torus(
            Vec3::new(-0.1, -0.3, -0.2),
            0.4,
            0.15,
            rings,
            segments,
        )),
        material: Material::diffuse(Vec3::new(0.7, 0.6, 0.4)),
        two_sided: false,
    });
    Scene::new(objects, demo.views.clone()).expect("valid scene")
}

/// Triangles about a third of a cell across at n = 100: most are sampled by
/// no ray of a subfield, so the eye must follow the mesh from those that are.
#[test]
fn the_eye_sees_a_dense_mesh_as_ray_casting_does() {
    let scene = dense_mesh_scene(240, 80);
    let field = build(&scene, 100, 8);
    let bvh = Bvh::from_primitives(&field.geometry.primitives);
    let mut view = field.views[0].clone();
    view.width = 200;
    view.height = 200;
    for every in [false, true] {
        let settings = RenderSettings {
            march_every_pixel: every,
            ..RenderSettings::default()
        };
        let c = coverage(&field, &bvh, &view, &settings).expect("the interpolated eye");
        eprintln!("march every pixel {every}: {c:?}");
        // docs/design.md: 99.9% or more (measured 99.98% and 99.97%).
        assert!(
            c.agreement() >= 0.999,
            "march every pixel {every}: only {:.2}% agree: {c:?}",
            100.0 * c.agreement()
        );
        assert!(
            c.behind * 1000 <= c.pixels,
            "march every pixel {every}: {} pixels see through a surface: {c:?}",
            c.behind
        );
    }
}

/// The count itself: a view whose eye sees nothing is all disagreement
/// where ray casting sees the box.
#[test]
fn coverage_counts_what_ray_casting_sees() {
    let scene = vlf::mitsuba::demo_scene();
    let field = build(&scene, 40, 4);
    let mut view = field.views[0].clone();
    view.width = 40;
    view.height = 40;
    let bvh = Bvh::from_primitives(&field.geometry.primitives);
    let c = coverage(&field, &bvh, &view, &RenderSettings::default()).expect("interpolated");
    assert_eq!(c.pixels, 1600);
    assert_eq!(
        c.agree + c.behind + c.in_front + c.other_object,
        c.pixels,
        "{c:?}"
    );
    // An empty BVH: every pixel where the eye sees the box is "in front".
    let empty = Bvh::from_primitives(&[]);
    let none = coverage(&field, &empty, &view, &RenderSettings::default()).expect("interpolated");
    assert_eq!(none.in_front, c.pixels - none.agree);
    assert!(none.in_front > 1000, "{none:?}");
    // The nearest look-up finds no surface to compare.
    let nearest = RenderSettings {
        reconstruction: vlf::render::Reconstruction::Nearest,
        ..RenderSettings::default()
    };
    assert!(coverage(&field, &bvh, &view, &nearest).is_none());
}
