//! The interpolated eye's shortcuts agree with what they stand for: the
//! irradiance maps with the field's own search, and the anchored frame
//! (every fourth pixel marched) with marching every pixel.

mod common;

use glam::Vec3;
use vlf::build::build_field_quietly;
use vlf::field::primitive::PrimKind;
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::propagate::PropagationParams;
use vlf::render::{
    interpolated_irradiance, render, render_counted, searched_irradiance, Reconstruction,
    RenderSettings, Visibility,
};

/// The default eye with visibility from the field (its march and anchors).
const FIELD: RenderSettings = RenderSettings {
    visibility: Visibility::Field,
    ..RenderSettings::DEFAULT
};

fn build(scene: &vlf::scene::Scene, n: u32, m: u32) -> LightField {
    build_field_quietly(
        scene,
        "test",
        FieldParams { n, m },
        &PropagationParams::default(),
    )
}

fn demo(n: u32, m: u32) -> LightField {
    build(&vlf::mitsuba::demo_scene(), n, m)
}

/// Distance to the first primitive along `(o, d)` by exact ray casting
/// (infinite when none).
fn exact_hit(geo: &vlf::field::FieldGeometry, o: Vec3, d: Vec3, t_min: f32) -> f32 {
    geo.primitives
        .iter()
        .filter_map(|p| p.intersect(o, d, t_min, f32::INFINITY))
        .fold(f32::INFINITY, f32::min)
}

/// A deterministic sequence in [0, 1).
fn uniform(i: u32) -> f32 {
    (vlf::sampling::hash(i) >> 8) as f32 / (1u32 << 24) as f32
}

#[test]
fn irradiance_maps_agree_with_the_field_search() {
    let field = demo(64, 6);
    let geo = &field.geometry;
    let mut tested = 0;
    let mut differ = 0;
    for (id, prim) in geo.primitives.iter().enumerate() {
        let material = geo.materials[prim.object as usize];
        let PrimKind::Quad {
            origin,
            edge_u,
            edge_v,
        } = prim.kind
        else {
            continue;
        };
        if material.kd == Vec3::ZERO {
            continue;
        }
        for s in 0..400u32 {
            let (u, v) = (uniform(2 * s + 7919 * id as u32), uniform(2 * s + 1));
            let p = origin + edge_u * u + edge_v * v;
            let mapped = interpolated_irradiance(&field, p, id as u32);
            let searched = searched_irradiance(&field, p, id as u32);
            tested += 1;
            if (mapped - searched).abs().max_element() > 1e-4 * searched.max_element().max(1e-3) {
                differ += 1;
            }
        }
    }
    assert!(tested >= 2000, "only {tested} points on diffuse rectangles");
    assert_eq!(
        differ, 0,
        "{differ} of {tested} points read other irradiance from the map"
    );
}

/// A dense mesh's triangles (each under a cell across) read their
/// irradiance from the field's search at their corners: at random points of
/// them it follows the search at the point itself, and a triangle larger
/// than a cell (the demo's walls are rectangles; here a coarse torus) is
/// still searched.
#[test]
fn small_triangles_read_their_corners_as_the_field_search() {
    let demo = vlf::mitsuba::demo_scene();
    let mut objects = demo.objects.clone();
    let torus = |rings, segments, center| vlf::scene::Object {
        name: "torus".into(),
        shape: vlf::scene::Shape::Mesh(common::meshes::torus(center, 0.3, 0.12, rings, segments)),
        material: vlf::scene::Material::diffuse(Vec3::new(0.7, 0.6, 0.4)),
        two_sided: false,
    };
    // At n = 64 a cell is about 0.05 across: the dense torus's triangles
    // are under a tenth of that, the coarse one's several cells.
    objects.push(torus(240, 80, Vec3::new(-0.3, -0.4, -0.2)));
    objects.push(torus(12, 6, Vec3::new(0.4, 0.3, -0.3)));
    let scene = vlf::scene::Scene::new(objects, demo.views.clone()).expect("valid scene");
    let field = build(&scene, 64, 6);
    let geo = &field.geometry;
    let (dense, coarse) = (
        scene.objects.len() as u32 - 2,
        scene.objects.len() as u32 - 1,
    );
    let (mut diff, mut total, mut points, mut coarse_same) = (0.0f64, 0.0f64, 0, true);
    for (id, prim) in geo.primitives.iter().enumerate() {
        let PrimKind::Triangle {
            corners: [a, b, c], ..
        } = prim.kind
        else {
            continue;
        };
        if prim.object != dense && prim.object != coarse {
            continue;
        }
        let (u, v) = (uniform(7 * id as u32), uniform(7 * id as u32 + 3));
        let (u, v) = if u + v > 1.0 {
            (1.0 - u, 1.0 - v)
        } else {
            (u, v)
        };
        let p = a + (b - a) * u + (c - a) * v;
        let mapped = interpolated_irradiance(&field, p, id as u32);
        let searched = searched_irradiance(&field, p, id as u32);
        if prim.object == coarse {
            coarse_same &= mapped == searched;
            continue;
        }
        diff += (mapped - searched).abs().element_sum() as f64;
        total += searched.element_sum() as f64;
        points += 1;
    }
    assert!(coarse_same, "a triangle larger than a cell is searched");
    // Every triangle of the dense torus (38 400) reads its corners.
    let maps = vlf::render::irradiance_maps(&field);
    assert_eq!(
        maps.small_triangles(),
        240 * 80 * 2,
        "triangles with corner maps"
    );
    assert!(points >= 30_000, "only {points} points on the dense torus");
    let relative = diff / total;
    eprintln!("small triangles: mean difference {relative:.4} of the searched irradiance");
    assert!(relative < 0.03, "mean difference {relative}");
    assert!(total > 0.0);
}

#[test]
fn sphere_maps_follow_the_field_search() {
    let field = demo(96, 8);
    let geo = &field.geometry;
    let (mut diff, mut total, mut points) = (0.0f64, 0.0f64, 0);
    for (id, prim) in geo.primitives.iter().enumerate() {
        let PrimKind::Sphere { center, radius } = prim.kind else {
            continue;
        };
        if geo.materials[prim.object as usize].kd == Vec3::ZERO {
            continue;
        }
        for s in 0..2000u32 {
            // Uniform on the sphere.
            let z = 2.0 * uniform(2 * s) - 1.0;
            let phi = std::f32::consts::TAU * uniform(2 * s + 1);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let p = center + Vec3::new(r * phi.cos(), r * phi.sin(), z) * radius;
            let mapped = interpolated_irradiance(&field, p, id as u32);
            let searched = searched_irradiance(&field, p, id as u32);
            diff += (mapped - searched).abs().element_sum() as f64;
            total += searched.element_sum() as f64;
            points += 1;
        }
    }
    assert!(points >= 2000, "no diffuse sphere in the demo");
    let relative = diff / total;
    eprintln!("sphere maps: mean difference {relative:.4} of the searched irradiance");
    // The map samples the search about once per element and interpolates;
    // the search itself is piecewise constant per element. docs/design.md:
    // within 1.2% (measured 1.13%).
    assert!(relative < 0.012, "mean difference {relative}");
}

#[test]
fn anchored_frame_matches_marching_every_pixel() {
    let field = demo(96, 8);
    let mut view = field.views[0].clone();
    view.width = 160;
    view.height = 160;
    let anchored = render(&field, &view, &FIELD);
    let marched = render(
        &field,
        &view,
        &RenderSettings {
            march_every_pixel: true,
            ..FIELD
        },
    );
    let pixels = anchored.pixels.len();
    let mut far = 0;
    let mut sum = 0.0;
    for (a, b) in anchored.pixels.iter().zip(&marched.pixels) {
        let d = (*a - *b).abs().max_element();
        sum += d as f64;
        if d > 0.1 * b.max_element().max(0.05) {
            far += 1;
        }
    }
    let mean = sum / pixels as f64;
    eprintln!("{far} of {pixels} pixels differ by over 10%, mean difference {mean:.5}");
    // The anchored frame meets exactly what the march finds in the field,
    // so it differs only where the march's tolerances do (edges, corners).
    // docs/design.md: all but 0.2% of the pixels (measured 35 of 25 600,
    // mean difference 0.00062).
    assert!(
        far * 1000 <= pixels * 2,
        "{far} of {pixels} pixels differ by over 10%"
    );
    assert!(mean < 0.001, "mean difference {mean}");
}

#[test]
fn frame_counts_say_what_was_marched() {
    let field = demo(64, 6);
    let mut view = field.views[0].clone();
    view.width = 64;
    view.height = 48;
    let pixels = 64 * 48;
    let anchors = 32 * 24;
    let (_, anchored) = render_counted(&field, &view, &FIELD);
    assert!(anchored.marches >= anchors, "{anchored:?}");
    assert!(anchored.met_pixels > 0 && anchored.met_pixels <= pixels - anchors);
    assert!(anchored.cells >= anchored.marches / 2 && anchored.tests > 0);
    assert_eq!(anchored.casts, 0);
    // Exact visibility casts every pixel's ray (and the mirror's bounces,
    // the edges' rays), marching none.
    let (_, cast) = render_counted(&field, &view, &RenderSettings::default());
    assert_eq!(cast.marches, 0, "{cast:?}");
    assert!(cast.casts > pixels, "{cast:?}");
    let every = RenderSettings {
        march_every_pixel: true,
        ..FIELD
    };
    let (_, marched) = render_counted(&field, &view, &every);
    assert_eq!(marched.met_pixels, 0);
    assert!(marched.marches >= pixels, "{marched:?}");
    assert!(marched.marches > anchored.marches);
    let nearest = RenderSettings {
        reconstruction: Reconstruction::Nearest,
        ..RenderSettings::default()
    };
    assert_eq!(
        render_counted(&field, &view, &nearest).1,
        Default::default()
    );
}

/// The march finds what exact ray casting against every primitive finds,
/// on a scene of meshes, spheres and rectangles (pinhole, every pixel).
#[test]
fn march_agrees_with_exact_ray_casting_on_meshes() {
    let path = common::shared("scenes/meshes_lens.xml");
    let options = vlf::mitsuba::LoadOptions {
        approximate: true,
        ..Default::default()
    };
    let scene = vlf::mitsuba::load_file(&path, &options)
        .expect("loads")
        .scene;
    let field = build(&scene, 120, 8);
    let geo = &field.geometry;
    let mut view = field.views[0].clone();
    view.aperture_radius = 0.0;
    view.width = 120;
    view.height = 120;
    let camera = view.rays();
    let t_min = 1e-4 * geo.grid.radius;
    let (mut wrong, mut pixels) = (0, 0);
    for y in 0..view.height {
        for x in 0..view.width {
            let (o, d) = camera.ray(x as f32 + 0.5, y as f32 + 0.5, glam::Vec2::ZERO);
            let exact = exact_hit(geo, o, d, t_min);
            let marched = vlf::render::march(geo, o, d, t_min).map_or(f32::INFINITY, |h| h.t);
            pixels += 1;
            // The same surface, or one within a cell of it (the field's
            // tolerance at edges and corners).
            if (exact.is_finite() != marched.is_finite())
                || (exact.is_finite() && (exact - marched).abs() > 2.0 * geo.grid.h)
            {
                wrong += 1;
            }
        }
    }
    eprintln!("{wrong} of {pixels} pixels marched to another surface");
    // README: 99.89-100% of the pixels agree with exact ray casting
    // (measured 12 of 14 400 wrong).
    assert!(
        wrong * 1000 <= pixels,
        "{wrong} of {pixels} pixels marched to another surface"
    );
}

#[test]
fn corners_of_a_closed_box_are_met_and_lit() {
    // The demo box seen from its opening: its view's diagonals run along the
    // edges where walls meet, where a column of the field may hold only the
    // plane a ray overshoots, or none it meets.
    let field = demo(100, 8);
    let geo = &field.geometry;
    let mut view = field.views[0].clone();
    view.width = 200;
    view.height = 200;
    let camera = view.rays();
    let t_min = 1e-4 * geo.grid.radius;
    let (mut missed, mut overshot) = (0, 0);
    for y in 0..view.height {
        for x in 0..view.width {
            let (o, d) = camera.ray(x as f32 + 0.5, y as f32 + 0.5, glam::Vec2::ZERO);
            let exact = exact_hit(geo, o, d, t_min);
            match vlf::render::march(geo, o, d, t_min) {
                None => missed += 1,
                // Beyond the nearest wall by more than rounding: on another
                // wall's plane past the corner.
                Some(hit) if hit.t > exact + 1e-3 * geo.grid.h => overshot += 1,
                Some(_) => {}
            }
        }
    }
    assert_eq!((missed, overshot), (0, 0), "pixels missed, overshot");
    // Every pixel of the closed box sees a lit surface, the glossy wall's
    // reflections at the corners included (a bounce from the line where two
    // walls meet must meet the other wall, not slip out of the box).
    let image = render(&field, &view, &RenderSettings::default());
    let black = image
        .pixels
        .iter()
        .filter(|p| p.max_element() <= 0.0)
        .count();
    assert_eq!(black, 0, "black pixels");
}
