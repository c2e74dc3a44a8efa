//! Benchmarks of the hot paths: rasterising one subfield, one propagation
//! cycle and one frame, on the built-in demo scene, and exact visibility's
//! casts on it and on a dense mesh.

use criterion::{criterion_group, criterion_main, Criterion};

/// The integration tests' meshes (a torus).
#[path = "../tests/common/meshes.rs"]
mod meshes;
use std::hint::black_box;
use vlf::build::{build_field, BuildHooks, BvhRays};
use vlf::field::bvh::Bvh;
use vlf::field::directions::DirectionSet;
use vlf::field::primitive::primitives_of;
use vlf::field::{planar_normals, rasterise_subfield, FieldGeometry, FieldParams, Grid};
use vlf::propagate::{propagate, DirectLighting, PropagationParams};
use vlf::render::{render, Reconstruction, RenderSettings, Visibility};

fn rasterise(c: &mut Criterion) {
    let scene = vlf::mitsuba::demo_scene();
    let (center, radius) = scene.bounding_sphere();
    let grid = Grid::new(center, radius, 300);
    let dirs = DirectionSet::hemicube(16);
    let prims = primitives_of(&scene);
    let bounds = scene.bounds();
    let normals = planar_normals(&prims);
    let oblique = dirs.len() / 3;
    c.bench_function("rasterise one subfield (demo, n=300)", |b| {
        b.iter(|| {
            black_box(rasterise_subfield(
                &grid,
                dirs.get(oblique),
                &prims,
                &normals,
                bounds,
            ))
        })
    });
}

fn cycle(c: &mut Criterion) {
    let scene = vlf::mitsuba::demo_scene();
    let geo = FieldGeometry::build(&scene, FieldParams { n: 120, m: 10 }, &|_| {});
    let bvh = Bvh::build(&scene);
    let rays = BvhRays {
        bvh: &bvh,
        scene: &scene,
    };
    // Emission (cycle 0) plus one gather through the field (cycle 1).
    let params = PropagationParams {
        direct: DirectLighting::Field,
        max_cycles: 2,
        threshold: 0.0,
        ..PropagationParams::default()
    };
    let mut group = c.benchmark_group("propagate");
    group.sample_size(10);
    group.bench_function("one diffuse+specular cycle (demo, n=120, m=10)", |b| {
        b.iter(|| black_box(propagate(&geo, &params, &rays, &|_| {}, &mut |_| {})))
    });
    group.finish();
}

fn frame(c: &mut Criterion) {
    let scene = vlf::mitsuba::demo_scene();
    let field = build_field(
        &scene,
        "demo",
        FieldParams { n: 150, m: 12 },
        &PropagationParams::default(),
        &mut BuildHooks {
            phase: &mut |_, _| {},
            tick: &|_| {},
            cycle: &mut |_| {},
        },
    );
    let view = field.views[0].clone();
    let mut group = c.benchmark_group("frame");
    group.sample_size(20);
    for mode in [
        Reconstruction::Nearest,
        Reconstruction::Interpolated,
        Reconstruction::Lens,
    ] {
        let settings = RenderSettings {
            reconstruction: mode,
            ..RenderSettings::default()
        };
        group.bench_function(format!("300x300 {mode:?} (demo, n=150, m=12)"), |b| {
            b.iter(|| black_box(render(&field, &view, &settings)))
        });
    }
    // The default eye with visibility from the field's march instead.
    let marched = RenderSettings {
        visibility: Visibility::Field,
        ..RenderSettings::default()
    };
    group.bench_function(
        "300x300 Interpolated, --visibility field (demo, n=150, m=12)",
        |b| b.iter(|| black_box(render(&field, &view, &marched))),
    );
    group.finish();
}

/// Exact visibility's casts: every pixel centre of a 300 x 300 view through
/// the hierarchy over the primitives of the demo, and of the demo with a
/// torus of 76 800 triangles (each about a fifth of a ray cell at n = 300).
fn casts(c: &mut Criterion) {
    let demo = vlf::mitsuba::demo_scene();
    let mut dense = demo.objects.clone();
    dense.push(vlf::scene::Object {
        name: "torus".into(),
        shape: vlf::scene::Shape::Mesh(meshes::torus(
            glam::Vec3::new(-0.1, -0.3, -0.2),
            0.4,
            0.15,
            480,
            80,
        )),
        material: vlf::scene::Material::diffuse(glam::Vec3::splat(0.6)),
        two_sided: false,
    });
    let dense = vlf::scene::Scene::new(dense, demo.views.clone()).expect("valid scene");
    let mut view = demo.views[0].clone();
    (view.width, view.height) = (300, 300);
    let mut group = c.benchmark_group("cast");
    group.sample_size(20);
    for (name, scene) in [
        ("demo", &demo),
        ("demo + torus of 76 800 triangles", &dense),
    ] {
        let bvh = Bvh::visibility_of(&primitives_of(scene));
        let camera = view.rays();
        group.bench_function(format!("300x300 pixel centres ({name})"), |b| {
            b.iter(|| {
                let mut hits = 0u32;
                for y in 0..300 {
                    for x in 0..300 {
                        let (o, d) = camera.ray(x as f32 + 0.5, y as f32 + 0.5, glam::Vec2::ZERO);
                        hits += bvh
                            .nearest_accepted(o, d, (1e-4, f32::INFINITY), |_, _| true)
                            .is_some() as u32;
                    }
                }
                black_box(hits)
            })
        });
        group.bench_function(
            format!("300x300 pixel centres, 4 x 4 packets ({name})"),
            |b| {
                b.iter(|| {
                    let mut hits = 0u32;
                    let mut found = [None; 16];
                    for y0 in (0..300).step_by(4) {
                        for x0 in (0..300).step_by(4) {
                            let rays: Vec<_> = (0..16)
                                .map(|j| {
                                    let (x, y) = (x0 + j % 4, y0 + j / 4);
                                    camera.ray(x as f32 + 0.5, y as f32 + 0.5, glam::Vec2::ZERO)
                                })
                                .collect();
                            bvh.nearest_of_packet(&rays, 1e-4, &mut found[..rays.len()]);
                            hits += found.iter().flatten().count() as u32;
                        }
                    }
                    black_box(hits)
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, rasterise, cycle, frame, casts);
criterion_main!(benches);
