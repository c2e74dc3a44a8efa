//! The paper's thin-lens eye (section 5): the lens rasterised into every
//! subfield, each ray striking it refracted through the subfield's focal
//! point onto the image plane.

use super::RenderSettings;
use crate::field::FieldGeometry;
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::scene::View;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// The paper's eye: rasterise the lens into every subfield, refract each ray
/// that strikes it through the thin lens onto the image plane.
pub(super) fn render_paper_lens(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
) -> Image {
    let geo = &field.geometry;
    let lens = PaperLens::new(geo, view, settings);
    let (w, h) = (lens.w, lens.h);
    // Fixed chunks of subfields, each with its own partial image, summed in
    // order: the same bytes for any number of threads.
    pub(super) const CHUNKS: usize = 16;
    let k_count = geo.subfield_count();
    let chunk_len = k_count.div_ceil(CHUNKS);
    let partial: Vec<(Vec<Vec3>, Vec<f32>)> = (0..CHUNKS)
        .into_par_iter()
        .map(|c| {
            let mut sums = (vec![Vec3::ZERO; w * h], vec![0.0f32; w * h]);
            for k in (c * chunk_len)..((c + 1) * chunk_len).min(k_count) {
                for flipped in [false, true] {
                    lens.splat_bundle(field, k, flipped, &mut sums);
                }
            }
            sums
        })
        .collect();
    let mut sum = vec![Vec3::ZERO; w * h];
    let mut wsum = vec![0.0f32; w * h];
    for (s, ws) in partial {
        for i in 0..w * h {
            sum[i] += s[i];
            wsum[i] += ws[i];
        }
    }
    let mut img = Image::new(view.width, view.height);
    for i in 0..w * h {
        if wsum[i] > 0.0 {
            img.pixels[i] = sum[i] / wsum[i];
        }
    }
    img
}

/// The paper's thin lens: a square of half-size `half` at the view's
/// origin, focusing the plane at the view's focus distance onto an image
/// plane `v` behind it.
pub(super) struct PaperLens<'a> {
    pub(super) view: &'a View,
    pub(super) right: Vec3,
    pub(super) tan: (f32, f32),
    pub(super) half: f32,
    pub(super) v: f32,
    pub(super) focal: f32,
    pub(super) corners: [Vec3; 4],
    pub(super) w: usize,
    pub(super) h: usize,
}

impl<'a> PaperLens<'a> {
    pub(super) fn new(geo: &FieldGeometry, view: &'a View, settings: &RenderSettings) -> Self {
        let right = view.right();
        // A pinhole view gets a lens that subtends about one direction cell
        // from the plane in focus, so that every focused point sends rays of
        // several subfields through it.
        let half = if view.aperture_radius > 0.0 {
            view.aperture_radius
        } else {
            (view.focus_distance * settings.paper_lens_cells * 2.0 / (geo.params.m as f32 - 1.0))
                .max(2.0 * geo.grid.h)
        };
        // Image plane at distance v behind the lens; the lens focuses the
        // plane at `focus_distance`: 1/f = 1/u + 1/v.
        let v = 1.0f32;
        let u = view.focus_distance;
        let centre = view.origin;
        PaperLens {
            view,
            right,
            tan: view.tan_half_fov(),
            half,
            v,
            focal: 1.0 / (1.0 / u + 1.0 / v),
            corners: [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .map(|(a, b)| centre + (right * a + view.up * b) * half),
            w: view.width as usize,
            h: view.height as usize,
        }
    }

    /// Adds to `(sum, wsum)` (per pixel) what the rays of subfield `k`
    /// travelling along `+w` (or `-w` where `flipped`) that strike the lens
    /// bring through it onto the image plane, each weighted by its
    /// direction's solid angle and cosine to the lens.
    pub(super) fn splat_bundle(
        &self,
        field: &LightField,
        k: usize,
        flipped: bool,
        (sum, wsum): &mut (Vec<Vec3>, Vec<f32>),
    ) {
        let geo = &field.geometry;
        let grid = &geo.grid;
        let (view, centre, right, half) = (self.view, self.view.origin, self.right, self.half);
        let (w, h, v, focal) = (self.w, self.h, self.v, self.focal);
        let dir = geo.directions.get(k);
        let sub = geo.subfield(k);
        let travel = if flipped { -dir.w } else { dir.w };
        let cos = -travel.dot(view.forward);
        if cos <= 1e-3 {
            return; // not travelling into the lens from the front
        }
        // Focal point of this bundle of parallel rays.
        let focus_point = centre + travel * (focal / cos);
        let proj = self.corners.map(|c| grid.to_frame(dir, c));
        let lo = proj
            .iter()
            .fold(Vec2::splat(f32::INFINITY), |a, p| a.min(p.truncate()));
        let hi = proj
            .iter()
            .fold(Vec2::splat(f32::NEG_INFINITY), |a, p| a.max(p.truncate()));
        let ia = (grid.cell_coord(lo.x) - 0.5).ceil() as i32;
        let ib = (grid.cell_coord(hi.x) - 0.5).floor() as i32;
        let ja = (grid.cell_coord(lo.y) - 0.5).ceil() as i32;
        let jb = (grid.cell_coord(hi.y) - 0.5).floor() as i32;
        for j in ja..=jb {
            for i in ia..=ib {
                let Some(range) = sub.ray(i, j) else { continue };
                // Where this ray meets the lens plane.
                let base = grid.point(dir, i, j, 0.0);
                let denom = dir.w.dot(view.forward);
                let zq = (centre - base).dot(view.forward) / denom;
                let q = base + dir.w * zq;
                let local = q - centre;
                if local.dot(right).abs() > half || local.dot(view.up).abs() > half {
                    continue;
                }
                // The segment holding q: the T-intersection before q in the travel direction.
                let found = if !flipped {
                    range.clone().rev().find(|&t| sub.depth(t) < zq)
                } else {
                    range.clone().find(|&t| sub.depth(t) > zq)
                };
                let Some(t) = found else { continue };
                if sub.along_w(t) == flipped {
                    continue; // a back face faces the lens
                }
                let radiance = field.radiance_out(k, t);
                // Refract through the focal point onto the image plane.
                let image_point = q + (focus_point - q) * (v / focal);
                let rel = image_point - centre;
                let x = -rel.dot(right) / (v * self.tan.0);
                let y = rel.dot(view.up) / (v * self.tan.1);
                let px = ((x + 1.0) * 0.5 * w as f32).floor();
                let py = ((y + 1.0) * 0.5 * h as f32).floor();
                if px < 0.0 || py < 0.0 || px >= w as f32 || py >= h as f32 {
                    continue;
                }
                let idx = py as usize * w + px as usize;
                let weight = dir.weight * cos;
                sum[idx] += radiance * weight;
                wsum[idx] += weight;
            }
        }
    }
}
