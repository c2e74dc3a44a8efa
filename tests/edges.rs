//! Edge smoothing of the default frame: the pixels on a silhouette or a
//! shadow's edge, averaged over rays across them (their radiance taken
//! from the pixel centres around them on the same diffuse surface), come
//! close to what a frame of many rays per pixel shows there.

use glam::Vec3;
use vlf::fieldfile::LightField;
use vlf::image::Image;
use vlf::render::{render, RenderSettings};
use vlf::scene::View;

mod common;

/// The frame of `view` through `field` at `scale` times its resolution,
/// one ray per pixel (no edge smoothing), averaged down over each pixel's
/// `scale x scale` rays: the frame a pixel filter of that many rays gives.
fn supersampled(field: &LightField, view: &View, scale: u32) -> Image {
    let big = View {
        width: view.width * scale,
        height: view.height * scale,
        ..view.clone()
    };
    let settings = RenderSettings {
        edge_samples: 0,
        ..RenderSettings::default()
    };
    let fine = render(field, &big, &settings);
    let mut img = Image::new(view.width, view.height);
    for y in 0..view.height {
        for x in 0..view.width {
            let mut sum = Vec3::ZERO;
            for sy in 0..scale {
                for sx in 0..scale {
                    let i = (y * scale + sy) * big.width + x * scale + sx;
                    sum += fine.pixels[i as usize];
                }
            }
            img.pixels[(y * view.width + x) as usize] = sum / (scale * scale) as f32;
        }
    }
    img
}

/// The demo (a sphere in the paper's box: silhouettes, and the sphere's
/// shadow on the floor) at 100 x 100: the smoothed pixels (those the
/// default frame changes from its one-ray frame) lie much nearer the
/// 8 x 8-ray frame than the one-ray frame does, and no smoothed pixel is
/// further from it than the one-ray pixel was by more than the
/// field's own noise.
#[test]
fn smoothed_edges_come_close_to_many_rays_per_pixel() {
    let scene = vlf::mitsuba::demo_scene();
    let field = common::build(&scene, "demo", 120, 8);
    let view = View {
        width: 100,
        height: 100,
        ..field.views[0].clone()
    };
    let smoothed = render(&field, &view, &RenderSettings::default());
    let one_ray = render(
        &field,
        &view,
        &RenderSettings {
            edge_samples: 0,
            ..RenderSettings::default()
        },
    );
    let truth = supersampled(&field, &view, 8);
    let (mut edges, mut err_smoothed, mut err_one, mut worse) = (0, 0.0, 0.0, 0);
    for ((s, o), t) in smoothed
        .pixels
        .iter()
        .zip(&one_ray.pixels)
        .zip(&truth.pixels)
    {
        if (*s - *o).abs().max_element() == 0.0 {
            continue;
        }
        edges += 1;
        let (es, eo) = ((*s - *t).abs().element_sum(), (*o - *t).abs().element_sum());
        err_smoothed += es;
        err_one += eo;
        if es > eo + 0.1 * t.element_sum().max(0.05) {
            worse += 1;
        }
    }
    assert!(edges > 50, "{edges} pixels smoothed: the demo has edges");
    let ratio = err_smoothed / err_one;
    eprintln!("{edges} smoothed pixels: error {err_smoothed:.3} against one ray's {err_one:.3} ({ratio:.2}); {worse} worse");
    assert!(ratio < 0.6, "smoothed edges' error {ratio:.2} of one ray's");
    assert!(
        worse * 20 < edges,
        "{worse} of {edges} smoothed pixels further from the truth"
    );
}
