//! The traced thin lens (`ThinLens::Traced`, src/render/defocus.rs) against
//! closed forms: a plane in focus is left as the pinhole sees it, a step
//! off focus is blurred over the thin-lens circle of confusion, and its
//! frame marches a bounded share of what the sampled lens marches.

use glam::Vec3;
use vlf::fieldfile::LightField;
use vlf::image::Image;
use vlf::render::{render, render_counted, RenderSettings, ThinLens};
use vlf::scene::{Material, Object, Scene, Shape, View};

mod common;

fn build(scene: &Scene, n: u32, m: u32) -> LightField {
    common::build(scene, "test", n, m)
}

/// A wall at z = -2 facing the eye at the origin: emitting radiance 1 left
/// of x = 0, black right of it.
fn step_wall() -> Scene {
    let rect = |name: &str, origin: Vec3, material: Material| Object {
        name: name.into(),
        shape: Shape::Rectangle {
            origin,
            edge_u: Vec3::X * 3.0,
            edge_v: Vec3::Y * 4.0,
        },
        material,
        two_sided: false,
    };
    let bright = Material {
        emission: Vec3::ONE,
        ..Material::black()
    };
    Scene::new(
        vec![
            rect("bright", Vec3::new(-3.0, -2.0, -2.0), bright),
            rect("dark", Vec3::new(0.0, -2.0, -2.0), Material::black()),
        ],
        vec![],
    )
    .expect("valid scene")
}

/// The eye at the origin looking down -z, 96 x 64, fov 40, with a lens.
fn eye(aperture: f32, focus: f32) -> View {
    let mut view = View::look_at("eye", Vec3::ZERO, -Vec3::Z, Vec3::Y, 40.0, 96, 64);
    view.aperture_radius = aperture;
    view.focus_distance = focus;
    view
}

fn traced(samples: u32) -> RenderSettings {
    RenderSettings {
        thin_lens: ThinLens::Traced,
        samples,
        ..RenderSettings::default()
    }
}

/// Mean over the rows of each column's first channel.
fn column_means(img: &Image) -> Vec<f32> {
    let (w, h) = (img.width as usize, img.height as usize);
    (0..w)
        .map(|x| (0..h).map(|y| img.pixels[y * w + x].x).sum::<f32>() / h as f32)
        .collect()
}

#[test]
fn a_plane_in_focus_is_left_as_the_pinhole_sees_it() {
    let field = build(&step_wall(), 64, 6);
    let pinhole = render(&field, &eye(0.0, 2.0), &RenderSettings::default());
    let lens = eye(0.05, 2.0);
    let image = render(&field, &lens, &traced(0));
    assert_eq!(
        image.pixels, pinhole.pixels,
        "in focus, the traced lens is the pinhole"
    );
    // The sampled lens samples each pixel's area anew: in focus, and with
    // the step on a pixel's boundary, every sample sees what the pixel's
    // centre sees (visibility is exact), so it agrees with the pinhole.
    let sampled = render(&field, &lens, &RenderSettings::default());
    let worst = sampled
        .pixels
        .iter()
        .zip(&pinhole.pixels)
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst <= 1e-6, "sampled in focus differs by {worst}");
}

/// The share of a disk of radius `r` whose centre lies `c` to the right of
/// a straight edge that lies left of the edge.
fn disk_left_of(c: f32, r: f32) -> f32 {
    let t = (c / r).clamp(-1.0, 1.0);
    (t.acos() - t * (1.0 - t * t).sqrt()) / std::f32::consts::PI
}

#[test]
fn a_step_off_focus_is_blurred_over_the_thin_lens_circle_of_confusion() {
    let field = build(&step_wall(), 64, 6);
    // Focused at 1, the wall at 2: each point spreads over a disk of
    // radius A W / (2 tan 20 deg) (1/2 - 1/1) in pixels, about 4.
    let (aperture, focus) = (0.06, 1.0);
    let view = eye(aperture, focus);
    let (tan_x, _) = view.tan_half_fov();
    let radius = aperture * view.width as f32 / (2.0 * tan_x) * (1.0 / focus - 0.5);
    assert!((3.5..4.5).contains(&radius), "{radius}");
    // The edge (x = 0) lies between columns 47 and 48; each pixel is the
    // disk's share averaged over the pixel.
    let expected = |x: usize| {
        let n = 32;
        (0..n)
            .map(|i| {
                let c = x as f32 + (i as f32 + 0.5) / n as f32 - 48.0;
                disk_left_of(c, radius)
            })
            .sum::<f32>()
            / n as f32
    };
    let worst = |img: &Image| {
        column_means(img)
            .iter()
            .enumerate()
            .map(|(x, &v)| (v - expected(x)).abs())
            .fold(0.0f32, f32::max)
    };
    let image = render(&field, &view, &traced(64));
    assert!(
        worst(&image) < 0.06,
        "traced: {:?}",
        column_means(&image)[40..56].to_vec()
    );
    // The pinhole frame of the view, unblurred, is far from it.
    let pinhole = render(&field, &eye(0.0, focus), &RenderSettings::default());
    assert!(worst(&pinhole) > 0.3);
}

#[test]
fn a_traced_lens_frame_marches_a_bounded_share_of_the_sampled_one() {
    let field = build(&vlf::mitsuba::demo_scene(), 48, 5);
    let mut view = field.views[0].clone();
    (view.width, view.height) = (96, 96);
    view.aperture_radius = 0.05;
    // Rays that find their surface anew: cast (the default) or marched.
    let marches = |view: &View, settings: &RenderSettings| {
        let counts = render_counted(&field, view, settings).1;
        counts.marches + counts.casts
    };
    let traced = marches(&view, &traced(0));
    let sampled = marches(&view, &RenderSettings::default());
    let mut pinhole_view = view.clone();
    pinhole_view.aperture_radius = 0.0;
    let pinhole = marches(&pinhole_view, &RenderSettings::default());
    eprintln!("marches: pinhole {pinhole}, traced {traced}, sampled {sampled}");
    assert!(traced <= 6 * pinhole, "traced {traced}, pinhole {pinhole}");
    assert!(
        sampled > 6 * pinhole,
        "sampled {sampled}, pinhole {pinhole}"
    );
}
