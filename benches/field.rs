//! Benchmarks of the hot paths: rasterising one subfield, one propagation
//! cycle and one frame, on the built-in demo scene.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use vlf::build::{build_field, BuildHooks, BvhRays};
use vlf::field::bvh::Bvh;
use vlf::field::directions::DirectionSet;
use vlf::field::primitive::primitives_of;
use vlf::field::{planar_normals, rasterise_subfield, FieldGeometry, FieldParams, Grid};
use vlf::propagate::{propagate, DirectLighting, PropagationParams};
use vlf::render::{render, Reconstruction, RenderSettings};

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
    group.finish();
}

criterion_group!(benches, rasterise, cycle, frame);
criterion_main!(benches);
