//! Checks with known answers (method notes section 7): the furnace cycle by
//! cycle, a spherical emitter over a plane, an ideal mirror, and the energy books.

use glam::Vec3;
use vlf::build::{build_field, BuildHooks};
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::propagate::{CycleReport, DirectLighting, PropagationParams, Transport};
use vlf::render::{interpolated_irradiance, render, Reconstruction, RenderSettings};
use vlf::scene::{Material, Object, Scene, Shape, View};

fn build(scene: &Scene, n: u32, m: u32, prop: PropagationParams) -> (LightField, Vec<CycleReport>) {
    let mut reports = Vec::new();
    let field = build_field(
        scene,
        "test",
        FieldParams { n, m },
        &prop,
        &mut BuildHooks {
            phase: &mut |_, _| {},
            tick: &|_| {},
            cycle: &mut |r| reports.push(*r),
        },
    );
    (field, reports)
}

fn rect(name: &str, origin: Vec3, edge_u: Vec3, edge_v: Vec3, material: Material) -> Object {
    Object {
        name: name.into(),
        shape: Shape::Rectangle {
            origin,
            edge_u,
            edge_v,
        },
        material,
        two_sided: false,
    }
}

/// A closed box [-1,1]^3 of six inward-facing walls, all diffuse `rho`, all emitting `le`.
fn furnace(rho: f32, le: f32) -> Scene {
    let m = Material {
        kd: Vec3::splat(rho),
        emission: Vec3::splat(le),
        ..Material::black()
    };
    let (x, y, z) = (Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0);
    let c = Vec3::splat(-1.0);
    let o = Vec3::splat(1.0);
    Scene::new(
        vec![
            rect("floor", c, z, x, m),     // y = -1, normal +y
            rect("ceiling", o, -x, -z, m), // y = +1, normal -y
            rect("left", c, y, z, m),      // x = -1, normal +x
            rect("right", o, -z, -y, m),   // x = +1, normal -x
            rect("back", c, x, y, m),      // z = -1, normal +z
            rect("front", o, -y, -x, m),   // z = +1, normal -z
        ],
        vec![],
    )
    .expect("valid furnace")
}

fn mean_outgoing(field: &LightField) -> f32 {
    let mut sum = 0.0f64;
    let mut count = 0u64;
    for (k, sub) in field.geometry.subfields.iter().enumerate() {
        for t in 0..sub.len() {
            sum += field.radiance_out(k, t).x as f64;
            count += 1;
        }
    }
    (sum / count as f64) as f32
}

#[test]
fn furnace_walls_face_inwards() {
    let scene = furnace(0.5, 1.0);
    for o in &scene.objects {
        if let Shape::Rectangle {
            origin,
            edge_u,
            edge_v,
        } = o.shape
        {
            let centre = origin + 0.5 * (edge_u + edge_v);
            assert!(
                edge_u.cross(edge_v).dot(-centre) > 0.0,
                "{} faces out",
                o.name
            );
        }
    }
}

#[test]
fn furnace_cycle_by_cycle() {
    let (rho, le) = (0.5, 1.0);
    let scene = furnace(rho, le);
    for direct in [DirectLighting::Field, DirectLighting::Sampled] {
        for cycles in 1..=4u32 {
            let prop = PropagationParams {
                transport: Transport::Smooth,
                direct,
                threshold: 0.0,
                max_cycles: cycles,
                direct_samples: 16,
                ..PropagationParams::default()
            };
            let (field, reports) = build(&scene, 40, 6, prop);
            let expected: f32 = (0..cycles).map(|c| rho.powi(c as i32) * le).sum();
            let got = mean_outgoing(&field);
            assert!(
                (got / expected - 1.0).abs() < 0.02,
                "{direct:?} after {cycles} cycles: mean radiance {got}, expected {expected}"
            );
            // Closed: nothing escapes.
            for r in &reports {
                assert!(r.escaped.max_element() <= 1e-6 * reports[0].shot.x, "{r:?}");
            }
        }
    }
}

#[test]
fn furnace_converges_to_le_over_one_minus_rho_and_stays_black_without_light() {
    let (field, _) = build(
        &furnace(0.5, 1.0),
        32,
        5,
        PropagationParams {
            threshold: 1e-4,
            ..PropagationParams::default()
        },
    );
    let got = mean_outgoing(&field);
    assert!((got / 2.0 - 1.0).abs() < 0.02, "{got}");
    let (dark, _) = build(&furnace(0.5, 0.0), 24, 4, PropagationParams::default());
    assert_eq!(mean_outgoing(&dark), 0.0);
    // rho = 0: only the emitters are lit.
    let (bare, _) = build(&furnace(0.0, 1.0), 24, 4, PropagationParams::default());
    assert!((mean_outgoing(&bare) - 1.0).abs() < 1e-6);
}

#[test]
fn paper_transport_furnace_mean_is_right_on_average() {
    // The paper's push aliases per element but conserves the mean.
    let (field, _) = build(
        &furnace(0.5, 1.0),
        40,
        6,
        PropagationParams {
            transport: Transport::Paper,
            direct: DirectLighting::Field,
            threshold: 0.0,
            max_cycles: 2,
            ..PropagationParams::default()
        },
    );
    let got = mean_outgoing(&field);
    assert!((got / 1.5 - 1.0).abs() < 0.05, "{got}");
}

/// A small spherical emitter above a large diffuse plane: E = pi Le (r/D)^2 at the foot.
fn emitter_over_plane(r: f32, d: f32) -> Scene {
    Scene::new(
        vec![
            rect(
                "plane",
                Vec3::new(-1.0, 0.0, 1.0),
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -2.0),
                Material::diffuse(Vec3::splat(0.5)),
            ),
            Object {
                name: "lamp".into(),
                shape: Shape::Sphere {
                    center: Vec3::new(0.0, d, 0.0),
                    radius: r,
                },
                material: Material {
                    emission: Vec3::splat(3.0),
                    ..Material::black()
                },
                two_sided: false,
            },
        ],
        vec![],
    )
    .expect("valid scene")
}

#[test]
fn spherical_emitter_over_plane() {
    let (r, d) = (0.3, 0.8);
    let scene = emitter_over_plane(r, d);
    let expected = std::f32::consts::PI * 3.0 * (r / d).powi(2);
    // Through the field the emitter's cone is covered by whole direction
    // cells (about 50 here), so its edge is quantised: a few percent.
    for (direct, m, tol) in [
        (DirectLighting::Sampled, 6, 0.01),
        (DirectLighting::Field, 16, 0.10),
    ] {
        let (field, _) = build(
            &scene,
            120,
            m,
            PropagationParams {
                direct,
                max_cycles: 2,
                ..PropagationParams::default()
            },
        );
        let plane_prim = 0;
        let e = interpolated_irradiance(&field, Vec3::ZERO, plane_prim).x;
        assert!(
            (e / expected - 1.0).abs() < tol,
            "{direct:?}: E = {e}, expected {expected}"
        );
    }
}

#[test]
fn ideal_mirror_shows_the_emitter_at_its_radiance() {
    let le = 2.0;
    let scene = Scene::new(
        vec![
            rect(
                "mirror",
                Vec3::new(-1.0, -1.0, -1.0),
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 2.0, 0.0),
                Material {
                    ks: Vec3::ONE,
                    ..Material::black()
                },
            ),
            rect(
                "lamp",
                Vec3::new(0.6, -0.6, 0.5),
                Vec3::new(-1.2, 0.0, 0.0),
                Vec3::new(0.0, 1.2, 0.0),
                Material {
                    emission: Vec3::splat(le),
                    ..Material::black()
                },
            ),
        ],
        vec![],
    )
    .expect("valid scene");
    // The lamp faces the mirror (-z); look at the mirror from behind the lamp's edge.
    let (field, _) = build(&scene, 80, 8, PropagationParams::default());
    let view = View::look_at(
        "v",
        Vec3::new(0.0, 0.0, 0.45),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::Y,
        20.0,
        16,
        16,
    );
    for reconstruction in [Reconstruction::Interpolated, Reconstruction::Nearest] {
        let img = render(
            &field,
            &view,
            &RenderSettings {
                reconstruction,
                ..RenderSettings::default()
            },
        );
        let centre = img.get(8, 8).x;
        assert!(
            (centre / le - 1.0).abs() < 0.02,
            "{reconstruction:?}: {centre}"
        );
    }
}

/// The most of a cycle's shot power the books may leave unplaced, and of the
/// emitted power over all cycles, for the smooth gather (whose late cycles
/// read a subset of the directions) and the paper's push (docs/reliability.md).
fn residual_bounds(transport: Transport) -> (f32, f32) {
    match transport {
        Transport::Smooth => (0.10, 0.06),
        Transport::Paper => (0.03, 0.01),
    }
}

#[test]
fn energy_books_close_for_every_transport() {
    let scene = vlf::mitsuba::demo_scene();
    for (transport, direct) in [
        (Transport::Smooth, DirectLighting::Sampled),
        (Transport::Smooth, DirectLighting::Field),
        (Transport::Paper, DirectLighting::Field),
    ] {
        let (_, reports) = build(
            &scene,
            100,
            8,
            PropagationParams {
                transport,
                direct,
                threshold: 0.02,
                ..PropagationParams::default()
            },
        );
        // The absorbed power is summed at the receivers, independently of
        // what was shot: what the books cannot place (the residual: light
        // lost to surfaces that record nothing, or made or lost by the
        // discretisation) must stay small in every cycle and over all.
        let emitted = reports[0].shot.max_element();
        let (residual_per_cycle, residual_total) = residual_bounds(transport);
        let mut residual = Vec3::ZERO;
        for r in &reports {
            eprintln!(
                "{transport:?} {direct:?} cycle {}: residual {:.4} of shot",
                r.cycle,
                r.residual.max_element() / r.shot.max_element()
            );
            assert!(
                r.absorbed.min_element() >= 0.0 && r.escaped.min_element() >= 0.0,
                "{transport:?}: {r:?}"
            );
            assert!(
                r.residual.abs().max_element() <= residual_per_cycle * r.shot.max_element(),
                "{transport:?} {direct:?}: cycle {} leaves {} of {} unaccounted",
                r.cycle,
                r.residual,
                r.shot
            );
            residual += r.residual;
        }
        eprintln!(
            "{transport:?} {direct:?}: residual over all cycles {:.4} of the emitted power",
            residual.abs().max_element() / emitted
        );
        assert!(
            residual.abs().max_element() <= residual_total * emitted,
            "{transport:?} {direct:?}: {residual} of {emitted} W unaccounted"
        );
        assert!(
            reports.len() >= 3,
            "{transport:?}: only {} cycles",
            reports.len()
        );
    }
}

#[test]
fn closed_sphere_furnace_cycle_by_cycle() {
    // A two-sided sphere: its inside (the flipped copy) is a closed furnace.
    let (rho, le) = (0.6, 1.0);
    let scene = Scene::new(
        vec![Object {
            name: "shell".into(),
            shape: Shape::Sphere {
                center: Vec3::ZERO,
                radius: 1.0,
            },
            material: Material {
                kd: Vec3::splat(rho),
                emission: Vec3::splat(le),
                ..Material::black()
            },
            two_sided: true,
        }],
        vec![],
    )
    .expect("valid sphere");
    for cycles in 1..=4u32 {
        let (field, _) = build(
            &scene,
            48,
            6,
            PropagationParams {
                direct: DirectLighting::Field,
                threshold: 0.0,
                max_cycles: cycles,
                ..PropagationParams::default()
            },
        );
        // Mean over the inside's T-intersections (the flipped primitive).
        let (mut sum, mut count) = (0.0f64, 0u64);
        for (k, sub) in field.geometry.subfields.iter().enumerate() {
            for t in 0..sub.len() {
                let prim = (sub.prim(t) & !vlf::field::SAME) as usize;
                if field.geometry.primitives[prim].flipped {
                    sum += field.radiance_out(k, t).x as f64;
                    count += 1;
                }
            }
        }
        let got = (sum / count as f64) as f32;
        let expected: f32 = (0..cycles).map(|c| rho.powi(c as i32) * le).sum();
        assert!(
            (got / expected - 1.0).abs() < 0.02,
            "after {cycles} cycles: {got}, expected {expected}"
        );
    }
}
