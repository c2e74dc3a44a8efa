//! The reference path tracer against closed-form answers and Mitsuba 3's images.

mod common;

use glam::Vec3;
use std::path::Path;
use vlf::image::Image;
use vlf::reference::render;
use vlf::scene::{Material, Object, Scene, Shape, View};

fn object(name: &str, shape: Shape, material: Material) -> Object {
    Object {
        name: name.into(),
        shape,
        material,
        two_sided: false,
    }
}

/// The repository's copy of `paper_a_front.xml` (the same bytes as
/// `../shared/scenes/paper_a_front.xml`, tests/mitsuba.rs checks) through the
/// Mitsuba loader, at `width x height`.
fn paper_a_front(width: u32, height: u32) -> (Scene, View) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_a_front.xml");
    let loaded = vlf::mitsuba::load_file(&path, &vlf::mitsuba::LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut view = loaded.scene.views[0].clone();
    view.width = width;
    view.height = height;
    (loaded.scene, view)
}

fn mean(img: &Image) -> Vec3 {
    img.pixels.iter().copied().sum::<Vec3>() / img.pixels.len() as f32
}

/// Averages `k x k` blocks (the size must divide).
fn downsample(img: &Image, k: u32) -> Image {
    let (w, h) = (img.width / k, img.height / k);
    let mut out = Image::new(w, h);
    for y in 0..img.height {
        for x in 0..img.width {
            out.pixels[((y / k) * w + x / k) as usize] += img.get(x, y) / (k * k) as f32;
        }
    }
    out
}

fn rmse(a: &Image, b: &Image) -> f32 {
    let sum: f32 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (*p - *q).length_squared())
        .sum();
    (sum / (3 * a.pixels.len()) as f32).sqrt()
}

/// A camera inside a closed two-sided sphere that reflects `rho` and emits
/// `le` everywhere sees `le / (1 - rho)` in every pixel, whatever the mix of
/// diffuse and mirror lobes making up `rho`. (A glossy lobe has no such closed
/// form: single-scattering microfacets lose energy; the unit tests check it.)
#[test]
fn furnace_converges_to_the_geometric_series() {
    let le = 0.5;
    let materials = [
        (Vec3::splat(0.6), Vec3::ZERO, 0.0),
        (Vec3::splat(0.12), Vec3::splat(0.5), 0.0),
    ];
    for (kd, ks, glossiness) in materials {
        let mut o = object(
            "shell",
            Shape::Sphere {
                center: Vec3::ZERO,
                radius: 1.0,
            },
            Material {
                kd,
                ks,
                glossiness,
                emission: Vec3::splat(le),
                ..Material::black()
            },
        );
        o.two_sided = true;
        let view = View::look_at(
            "v",
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::ZERO,
            Vec3::Y,
            60.0,
            16,
            16,
        );
        let scene = Scene::new(vec![o], vec![view.clone()]).unwrap();
        let img = render(&scene, &view, 64, None);
        let want = Vec3::splat(le) / (Vec3::ONE - kd - ks);
        let got = mean(&img);
        let err = ((got - want) / want).abs().max_element();
        assert!(
            err < 0.02,
            "kd {kd} ks {ks} alpha {glossiness}: {got} vs {want}"
        );
    }
}

/// A small spherical emitter (radius r, radiance Le) at distance D above a
/// white diffuse plane lights its foot point with E = pi Le (r/D)^2, so the
/// plane's radiance there is kd Le (r/D)^2.
#[test]
fn small_sphere_lights_a_plane_by_the_inverse_square_law() {
    let (r, d, le, kd) = (0.05f32, 1.0f32, 100.0f32, 0.8f32);
    let plane = object(
        "plane",
        Shape::Rectangle {
            origin: Vec3::new(-50.0, 0.0, 50.0),
            edge_u: Vec3::new(100.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, -100.0),
        },
        Material::diffuse(Vec3::splat(kd)),
    );
    let light = object(
        "light",
        Shape::Sphere {
            center: Vec3::new(0.0, d, 0.0),
            radius: r,
        },
        Material {
            emission: Vec3::splat(le),
            ..Material::black()
        },
    );
    // Look at the foot point from the side, through a narrow field of view.
    let view = View::look_at(
        "v",
        Vec3::new(0.0, 0.3, 0.6),
        Vec3::ZERO,
        Vec3::Y,
        0.5,
        8,
        8,
    );
    let scene = Scene::new(vec![plane, light], vec![view.clone()]).unwrap();
    let img = render(&scene, &view, 64, None);
    // Point light of radius r: E = pi Le sin^2(theta_max) = pi Le r^2 / D^2 exactly
    // at the foot point; one bounce off the black light adds nothing.
    let want = kd * le * (r / d) * (r / d);
    let got = mean(&img).x;
    assert!((got - want).abs() < 0.01 * want, "{got} vs {want}");
}

/// An ideal mirror (ks = 1) shows an emitter at its own radiance.
#[test]
fn mirror_shows_the_emitter_at_full_radiance() {
    let mirror = object(
        "mirror",
        Shape::Rectangle {
            origin: Vec3::new(-1.0, -1.0, 0.0),
            edge_u: Vec3::new(2.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 2.0, 0.0),
        },
        Material {
            ks: Vec3::ONE,
            ..Material::black()
        },
    );
    // A big emitter facing the mirror, behind the camera: front faces -z.
    let light = object(
        "light",
        Shape::Rectangle {
            origin: Vec3::new(-5.0, -5.0, 3.0),
            edge_u: Vec3::new(0.0, 10.0, 0.0),
            edge_v: Vec3::new(10.0, 0.0, 0.0),
        },
        Material {
            emission: Vec3::new(1.0, 2.0, 3.0),
            ..Material::black()
        },
    );
    let view = View::look_at(
        "v",
        Vec3::new(0.0, 0.0, 2.0),
        Vec3::ZERO,
        Vec3::Y,
        20.0,
        8,
        8,
    );
    let scene = Scene::new(vec![mirror, light], vec![view.clone()]).unwrap();
    let img = render(&scene, &view, 4, None);
    for p in &img.pixels {
        assert!(
            (*p - Vec3::new(1.0, 2.0, 3.0)).abs().max_element() < 1e-4,
            "{p}"
        );
    }
}

#[test]
fn same_bytes_for_any_thread_count() {
    let (scene, view) = paper_a_front(24, 20);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&scene, &view, 4, None))
    };
    assert_eq!(run(1), run(3));
}

/// Against Mitsuba 3 at 4096 spp: the mean radiance agrees within 2%, and the
/// error of a 4x4-box-downsampled image falls as the sample count grows, to
/// below a bound measured with margin.
///
/// The means differ by +1.2% (red), +0.3% (green), +0.6% (blue): not noise,
/// but Mitsuba 3's `blendbsdf` of `diffuse` and `conductor`, which falls short
/// of the closed form in a furnace (1.18 instead of 1.32 for kd 0.12 + ks 0.5,
/// Le 0.5) while pure diffuse and pure mirror scenes agree to 0.03%.
#[test]
fn paper_a_front_agrees_with_mitsuba() {
    let reference = Image::load(&common::shared("refs/paper_a_front.exr")).unwrap();
    let (scene, view) = paper_a_front(reference.width, reference.height);
    let low = render(&scene, &view, 4, None);
    let high = render(&scene, &view, 16, None);

    let (m_ref, m_high) = (mean(&reference), mean(&high));
    let rel = ((m_high - m_ref) / m_ref).abs().max_element();
    assert!(
        rel < 0.02,
        "mean radiance {m_high} vs Mitsuba {m_ref} ({:.2}%)",
        rel * 100.0
    );

    let small_ref = downsample(&reference, 4);
    let (e_low, e_high) = (
        rmse(&downsample(&low, 4), &small_ref),
        rmse(&downsample(&high, 4), &small_ref),
    );
    println!("4x4-downsampled RMSE: {e_low:.4} at 4 spp, {e_high:.4} at 16 spp; mean {m_high} vs {m_ref}");
    // Pure noise halves when the samples quadruple; a bias would stop that.
    assert!(
        e_high < 0.65 * e_low,
        "error does not shrink: {e_low} -> {e_high}"
    );
    assert!(e_high < E_HIGH_BOUND, "RMSE {e_high} above {E_HIGH_BOUND}");
}

/// 4x4-downsampled RMSE at 16 spp: measured 0.0112 (0.0247 at 4 spp), plus margin.
const E_HIGH_BOUND: f32 = 0.016;
