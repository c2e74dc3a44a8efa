//! The default eye sees what exact ray casting sees: on meshes much denser
//! than the field's cells, the first surface at each pixel agrees with the
//! BVH over the same primitives.

use glam::Vec3;
use vlf::field::bvh::Bvh;
use vlf::fieldfile::LightField;
use vlf::render::coverage::coverage;
use vlf::render::{RenderSettings, Visibility};
use vlf::scene::{Material, Object, Scene, Shape};

mod common;

/// The default eye with visibility from the field (its march), which these
/// tests check against ray casting.
const FIELD: RenderSettings = RenderSettings {
    visibility: Visibility::Field,
    ..RenderSettings::DEFAULT
};

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    common::build(scene, "test", n, m)
}

/// The demo box with a dense torus in it, seen by the demo's view.
fn dense_mesh_scene(rings: u32, segments: u32) -> Scene {
    let demo = vlf::mitsuba::demo_scene();
    let mut objects = demo.objects.clone();
    objects.push(Object {
        name: "torus".into(),
        shape: Shape::Mesh(common::meshes::torus(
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
            visibility: Visibility::Field,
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
    let c = coverage(&field, &bvh, &view, &FIELD).expect("interpolated");
    assert_eq!(c.pixels, 1600);
    assert_eq!(
        c.agree + c.behind + c.in_front + c.other_object,
        c.pixels,
        "{c:?}"
    );
    // An empty BVH: every pixel where the eye sees the box is "in front".
    let empty = Bvh::from_primitives(&[]);
    let none = coverage(&field, &empty, &view, &FIELD).expect("interpolated");
    assert_eq!(none.in_front, c.pixels - none.agree);
    assert!(none.in_front > 1000, "{none:?}");
    // The nearest look-up finds no surface to compare.
    let nearest = RenderSettings {
        reconstruction: vlf::render::Reconstruction::Nearest,
        ..RenderSettings::default()
    };
    assert!(coverage(&field, &bvh, &view, &nearest).is_none());
}

/// Coverage of `view` (every pixel marched, then the default frame), with
/// what sees through a surface.
fn both_frames(
    field: &LightField,
    view: &vlf::scene::View,
) -> [vlf::render::coverage::Coverage; 2] {
    let bvh = Bvh::from_primitives(&field.geometry.primitives);
    [true, false].map(|every| {
        let settings = RenderSettings {
            march_every_pixel: every,
            visibility: Visibility::Field,
            ..RenderSettings::default()
        };
        coverage(field, &bvh, view, &settings).expect("the interpolated eye")
    })
}

/// Where a surface begins or ends within a cell of where the eye's ray
/// crosses it (a sphere's silhouette close to the eye, a box mesh's edges,
/// the near edges of the room), the column of the crossing may hold no
/// sample of it: the eye must read the neighbouring columns' samples
/// (`vlf::field::Rims`) and never see through to what lies behind; and a
/// pixel between anchors must not take a box mesh's face behind the edge
/// for the one in front. Without the neighbours' samples 13 marched pixels
/// saw through here; without the second, 6 of the default frame.
#[test]
fn no_pixel_sees_through_an_edge_or_silhouette() {
    let demo = vlf::mitsuba::demo_scene();
    let eye = demo.views[0].origin;
    let forward = demo.views[0].forward;
    let mut objects = demo.objects.clone();
    objects.push(Object {
        name: "near sphere".into(),
        shape: Shape::Sphere {
            center: eye + forward * 0.6 + Vec3::new(0.1, -0.05, 0.0),
            radius: 0.08,
        },
        material: Material::diffuse(Vec3::splat(0.6)),
        two_sided: false,
    });
    objects.push(Object {
        name: "crate".into(),
        shape: Shape::Mesh(common::meshes::shared_vertex_box(
            Vec3::new(-0.3, -0.55, 0.1),
            0.3,
            0.6,
            0.3,
        )),
        material: Material::diffuse(Vec3::new(0.5, 0.4, 0.3)),
        two_sided: false,
    });
    let scene = Scene::new(objects, demo.views.clone()).expect("valid scene");
    let field = build(&scene, 80, 6);
    let mut view = field.views[0].clone();
    view.width = 160;
    view.height = 160;
    for (c, every) in both_frames(&field, &view).iter().zip([true, false]) {
        eprintln!("march every pixel {every}: {c:?}");
        assert_eq!(c.behind, 0, "march every pixel {every}: {c:?}");
        assert!(c.agreement() >= 0.998, "march every pixel {every}: {c:?}");
    }
}

/// The shared scenes of the kinds users bring (a closed room from inside
/// at fov 80 with a crate mesh, a sphere close to a thin lens, a dense
/// knot): at n = 120, m = 10 no pixel of the default frame (nor of every
/// pixel marched) sees through a surface, but for a few at the knot's
/// grazing silhouettes.
#[test]
fn shared_scenes_are_seen_as_ray_casting_sees_them() {
    // (knot_box: 83 of 90000 at this coarse n, beside contours whose
    // normal is within a few degrees of the subfield's plane.)
    for (name, most_behind) in [("closed_room", 0), ("near_lens", 0), ("knot_box", 120)] {
        let path = common::shared(&format!("scenes/{name}.xml"));
        let loaded = vlf::mitsuba::load_file(&path, &vlf::mitsuba::LoadOptions::default())
            .expect("shared scene loads");
        let field = build(&loaded.scene, 120, 10);
        let view = field.views[0].clone();
        let (_, counts) = vlf::render::render_counted(&field, &view, &FIELD);
        eprintln!("{name}: {counts:?}");
        // The dense knot is walked (measured at this n: about 8 triangles
        // per march), the room's crate and mirror mesh less.
        if name == "knot_box" {
            assert!(counts.walk_steps > counts.marches, "{counts:?}");
        }
        for (c, every) in both_frames(&field, &view).iter().zip([true, false]) {
            eprintln!("{name}, march every pixel {every}: {c:?}");
            assert!(
                c.behind <= most_behind,
                "{name}, march every pixel {every}: {c:?}"
            );
            assert!(
                c.agreement() >= 0.998,
                "{name}, march every pixel {every}: {c:?}"
            );
        }
    }
}

/// The first surface of each pixel by testing every primitive of the field
/// (no hierarchy): the nearest crossing beyond the eye's `t_min`, on the
/// side the ray meets (a two-sided object's flipped copy where it meets the
/// back).
fn brute_force(field: &LightField, o: Vec3, d: Vec3, t_min: f32) -> Option<(u32, f32)> {
    let geo = &field.geometry;
    let mut best: Option<(u32, f32)> = None;
    for (p, prim) in geo.primitives.iter().enumerate() {
        if prim.flipped {
            continue;
        }
        if let Some(t) = prim.intersect(o, d, t_min, best.map_or(f32::INFINITY, |b| b.1)) {
            best = Some((p as u32, t));
        }
    }
    best.map(|(p, t)| {
        let twin = geo.twins[p as usize];
        let back = geo.primitives[p as usize]
            .geometric_normal(o + d * t)
            .dot(d)
            > 0.0;
        (if back && twin != u32::MAX { twin } else { p }, t)
    })
}

/// With exact visibility (the default) every pixel's first surface is the
/// nearest crossing of its ray with any primitive, on the side it meets:
/// on a torus of triangles a third of a cell across, on a mesh box's edges
/// and the back of a two-sided card.
#[test]
fn exact_visibility_finds_the_nearest_crossing_of_every_pixel() {
    let mut scene = dense_mesh_scene(240, 80);
    scene.objects.push(Object {
        name: "crate".into(),
        shape: Shape::Mesh(common::meshes::shared_vertex_box(
            Vec3::new(0.35, -0.55, 0.1),
            0.3,
            0.6,
            0.3,
        )),
        material: Material::diffuse(Vec3::new(0.5, 0.4, 0.3)),
        two_sided: false,
    });
    // A two-sided card turned away from the eye: its back is seen.
    scene.objects.push(Object {
        name: "card".into(),
        shape: Shape::Rectangle {
            origin: Vec3::new(-0.6, 0.1, 0.4),
            edge_u: Vec3::Y * 0.3,
            edge_v: Vec3::X * 0.3,
        },
        material: Material::diffuse(Vec3::splat(0.5)),
        two_sided: true,
    });
    let scene = Scene::new(scene.objects, scene.views).expect("valid scene");
    let field = build(&scene, 60, 4);
    let mut view = field.views[0].clone();
    view.width = 120;
    view.height = 120;
    let settings = RenderSettings::default();
    assert_eq!(settings.visibility, Visibility::Exact);
    let seen = vlf::render::first_surfaces(&field, &view, &settings).expect("interpolated");
    let camera = view.rays();
    let t_min = vlf::tolerance::surface_offset(field.geometry.grid.radius);
    let (mut differ, mut backs) = (0, 0);
    for (i, eye) in seen.iter().enumerate() {
        let (x, y) = ((i % 120) as f32 + 0.5, (i / 120) as f32 + 0.5);
        let (o, d) = camera.ray(x, y, glam::Vec2::ZERO);
        let exact = brute_force(&field, o, d, t_min);
        let eye = eye.map(|h| (h.prim, h.t));
        backs += exact.is_some_and(|(p, _)| field.geometry.primitives[p as usize].flipped) as u32;
        let same = match (eye, exact) {
            (None, None) => true,
            // (Where the ray meets two primitives at one depth, on the line
            // two walls share, either is right.)
            (Some((a, s)), Some((b, t))) => {
                (s - t).abs() <= 1e-5 * t
                    && (a == b
                        || field.geometry.twins[b as usize] != a
                            && field.geometry.primitives[a as usize]
                                .intersect(o, d, s * (1.0 - 1e-5), s * (1.0 + 1e-5))
                                .is_some())
            }
            _ => false,
        };
        if !same {
            differ += 1;
            eprintln!("pixel {i}: eye {eye:?}, every primitive {exact:?}");
        }
    }
    assert_eq!(differ, 0, "{differ} pixels differ");
    // The card's back covers about 0.3 / 4 of the view across and down.
    assert!(backs > 50, "the card's back is seen at {backs} pixels");
}
