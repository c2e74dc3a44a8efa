//! Depth of field from the pinhole frame: each lens sample's ray followed
//! across the pinhole image by its depth, marched through the field only
//! where it passes behind an edge.
//!
//! A thin lens of radius `A` focused at camera depth `F` sends the sample
//! through lens point `A u` (`u` in the unit disk) and pixel position `p`
//! along a ray that the pinhole camera at the lens centre sees as a straight
//! line through `p`: at camera depth `z` the ray's point projects to
//! `p + k(u) (1/z - 1/F)` pixels, `k(u) = A u` in pixels per unit of the
//! image plane. So the ray is followed in the pinhole image, a pixel a step
//! from the nearest depth the image shows around `p` to the farthest, and
//! the first pixel whose surface lies no farther than the ray there is what
//! it sees: the pinhole frame's radiance at that pixel (the same surface
//! point, seen from the lens centre rather than the lens point). Where the
//! depth the ray meets jumps (it passes behind a silhouette, where the lens
//! sees what the pinhole cannot) or leaves the image, the sample is marched
//! through the field and shaded as the sampled lens does. Pixels whose
//! every lens ray stays within half a pixel of their centre (in focus)
//! keep the pinhole frame's radiance.

use super::frame::render_anchored_layers;
use super::lookup::summed_radiance;
use super::{RenderSettings, Tally};
use crate::field::SurfaceHit;
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::sampling::{concentric_disk, hash, sample_2d};
use crate::scene::View;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Side in pixels of the tiles over which the depth range a lens ray can
/// meet is bounded.
const TILE: usize = 8;

/// The pinhole frame's depth: per pixel (row by row) the inverse camera
/// depth `1/z` of the surface its centre ray sees (0 for none: at
/// infinity) and that surface's primitive (`u32::MAX` for none).
pub(super) struct DepthImage {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) inv_depth: Vec<f32>,
    pub(super) prim: Vec<u32>,
}

impl DepthImage {
    /// From the first surfaces `seen` through each pixel of `view`.
    pub(super) fn of(view: &View, seen: &[Option<SurfaceHit>]) -> Self {
        let inv = |hit: &Option<SurfaceHit>| {
            hit.map_or(0.0, |h| {
                let z = (h.point - view.origin).dot(view.forward);
                1.0 / z.max(1e-6)
            })
        };
        DepthImage {
            w: view.width as usize,
            h: view.height as usize,
            inv_depth: seen.iter().map(inv).collect(),
            prim: seen
                .iter()
                .map(|s| s.map_or(u32::MAX, |h| h.prim))
                .collect(),
        }
    }
}

/// How a thin lens moves what a pixel sees with depth.
#[derive(Debug, Clone, Copy)]
pub(super) struct LensShift {
    /// Pixels the image point moves per unit of inverse depth, for the lens
    /// points `(1, 0)` (along x) and `(0, 1)` (along y).
    pub(super) k: Vec2,
    /// Inverse depth of the plane in focus.
    pub(super) focus: f32,
}

impl LensShift {
    /// Of `view`'s lens.
    pub(super) fn of(view: &View) -> Self {
        let (tan_x, tan_y) = view.tan_half_fov();
        let a = view.aperture_radius;
        LensShift {
            k: Vec2::new(
                a * view.width as f32 / (2.0 * tan_x),
                -a * view.height as f32 / (2.0 * tan_y),
            ),
            focus: 1.0 / view.focus_distance,
        }
    }

    /// The largest shift in pixels, over the lens, of a point whose inverse
    /// depth lies in `[lo, hi]` (the radius of its circle of confusion).
    pub(super) fn radius(&self, hi: f32, lo: f32) -> f32 {
        let k = self.k.x.abs().max(self.k.y.abs());
        k * (hi - self.focus).max(self.focus - lo).max(0.0)
    }
}

/// The pinhole image's depth by tiles of [`TILE`] x [`TILE`] pixels (row
/// by row, `tx` a row).
pub(super) struct Tiles {
    pub(super) tx: usize,
    /// The highest and lowest inverse depth each tile's pixels show.
    pub(super) own: Vec<(f32, f32)>,
    /// The highest and lowest inverse depth any lens ray through a tile's
    /// pixels can meet: the range over every pixel within the largest
    /// circle of confusion of that range. Found from the whole image's
    /// range, then narrowed once (a range over a smaller neighbourhood is
    /// narrower, so its circle stays inside).
    pub(super) reach: Vec<(f32, f32)>,
}

impl Tiles {
    /// Of `depth` seen through `lens`.
    pub(super) fn of(depth: &DepthImage, lens: &LensShift) -> Self {
        let (tx, ty) = (depth.w.div_ceil(TILE), depth.h.div_ceil(TILE));
        let mut own = vec![(f32::NEG_INFINITY, f32::INFINITY); tx * ty];
        for (i, &s) in depth.inv_depth.iter().enumerate() {
            let t = (i / depth.w / TILE) * tx + (i % depth.w) / TILE;
            own[t] = (own[t].0.max(s), own[t].1.min(s));
        }
        let all = own.iter().fold((f32::NEG_INFINITY, f32::INFINITY), |a, r| {
            (a.0.max(r.0), a.1.min(r.1))
        });
        let tiles = |r: (f32, f32)| (lens.radius(r.0, r.1) + 1.0).ceil() as usize / TILE + 1;
        let first = dilate(&own, tx, ty, |_| tiles(all));
        let reach = dilate(&own, tx, ty, |t| tiles(first[t]));
        Tiles { tx, own, reach }
    }

    /// The tile of pixel `(x, y)`.
    fn of_pixel(&self, x: usize, y: usize) -> usize {
        (y / TILE) * self.tx + x / TILE
    }

    /// The highest inverse depth shown in the tiles of the box spanned by
    /// pixel positions `a` and `b` (both in the image).
    fn highest_between(&self, a: Vec2, b: Vec2) -> f32 {
        let (lo, hi) = (a.min(b), a.max(b));
        let (x0, x1) = (lo.x as usize / TILE, hi.x as usize / TILE);
        let (y0, y1) = (lo.y as usize / TILE, hi.y as usize / TILE);
        let mut m = f32::NEG_INFINITY;
        for y in y0..=y1 {
            for x in x0..=x1 {
                m = m.max(self.own[y * self.tx + x].0);
            }
        }
        m
    }
}

/// Each tile's range widened by the ranges of the tiles within
/// `radius(tile)` tiles of it.
fn dilate(
    own: &[(f32, f32)],
    tx: usize,
    ty: usize,
    radius: impl Fn(usize) -> usize,
) -> Vec<(f32, f32)> {
    (0..own.len())
        .map(|t| {
            let (x, y, r) = (t % tx, t / tx, radius(t));
            let mut range = own[t];
            for v in y.saturating_sub(r)..(y + r + 1).min(ty) {
                for u in x.saturating_sub(r)..(x + r + 1).min(tx) {
                    let o = own[v * tx + u];
                    range = (range.0.max(o.0), range.1.min(o.1));
                }
            }
            range
        })
        .collect()
}

/// What a lens ray followed across the pinhole image sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Seen {
    /// The surface the pinhole frame shows at this pixel (row by row).
    Pixel(usize),
    /// Not known from the image: the ray passed behind a jump in depth or
    /// left the image.
    Unknown,
}

/// A lens ray's line across the pinhole image: at inverse depth `w` it lies
/// over pixel position `p + k (w - focus)`.
struct Line<'a> {
    depth: &'a DepthImage,
    p: Vec2,
    k: Vec2,
    focus: f32,
}

impl Line<'_> {
    fn at(&self, w: f32) -> Option<Vec2> {
        let q = self.p + self.k * (w - self.focus);
        let (w, h) = (self.depth.w as f32, self.depth.h as f32);
        (q.x >= 0.0 && q.y >= 0.0 && q.x < w && q.y < h).then_some(q)
    }

    fn pixel(&self, q: Vec2) -> usize {
        q.y as usize * self.depth.w + q.x as usize
    }
}

/// Follows the ray through pixel position `p` (in pixels, continuous) and
/// lens point `u` across `depth`, from inverse depth `hi` down to `lo`, a
/// pixel a step, skipping [`TILE`] steps at once where the ray lies in
/// front of everything the tiles under them show. The ray meets the
/// surface of the pixel it was over at the step before once it lies behind
/// that surface, or the surface of the pixel it is over now once it lies
/// behind that; but where that is another primitive's surface, lying nearer
/// than the ray did a step before, the ray came to it from behind its
/// silhouette, and what it meets is not known.
pub(super) fn follow(
    depth: &DepthImage,
    tiles: &Tiles,
    lens: &LensShift,
    p: Vec2,
    u: Vec2,
    (hi, lo): (f32, f32),
) -> Seen {
    let line = Line {
        depth,
        p,
        k: lens.k * u,
        focus: lens.focus,
    };
    let span = (hi - lo).max(0.0);
    let steps = (span * line.k.length()).ceil() as usize;
    let dw = if steps == 0 { 0.0 } else { span / steps as f32 };
    let w_of = |i: usize| hi - dw * i as f32;
    let mut before: Option<usize> = None;
    let mut i = 0;
    while i <= steps {
        // TILE steps at once where the ray is in front of all they cross.
        let j = (i + TILE).min(steps);
        if j > i {
            let from = line.at(w_of(i.saturating_sub(1)));
            if let (Some(a), Some(b)) = (from, line.at(w_of(j))) {
                if w_of(j) > tiles.highest_between(a, b) {
                    before = Some(line.pixel(b));
                    i = j + 1;
                    continue;
                }
            }
        }
        let w = w_of(i);
        if let Some(b) = before.filter(|&b| w <= depth.inv_depth[b]) {
            return Seen::Pixel(b);
        }
        let Some(q) = line.at(w) else {
            return Seen::Unknown;
        };
        let at = line.pixel(q);
        let s = depth.inv_depth[at];
        if w <= s {
            // Another primitive nearer than the ray was a step before: the
            // ray came to it from behind its silhouette. (One convex or
            // flat primitive hides no part of itself.)
            let behind = before.is_some_and(|b| depth.prim[b] != depth.prim[at] && s > w + dw);
            return if behind {
                Seen::Unknown
            } else {
                Seen::Pixel(at)
            };
        }
        before = Some(at);
        i += 1;
    }
    Seen::Unknown
}

/// The thin-lens frame of `samples` lens samples per pixel formed from the
/// pinhole frame of the same view (see the module's notes): the default
/// eye with [`super::ThinLens::Traced`].
pub(super) fn render_defocused(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
    samples: u32,
) -> Image {
    let (pinhole, seen) = render_anchored_layers(field, view, settings, tally);
    let depth = DepthImage::of(view, &seen);
    let lens = LensShift::of(view);
    let tiles = Tiles::of(&depth, &lens);
    let camera = view.rays();
    let w = depth.w;
    // A pixel on an edge holds its area's mean, not what a lens ray meets
    // at one point in it: a ray that meets it is marched instead.
    let edge = |at: usize| pinhole.centre.pixels[at] != pinhole.smoothed.pixels[at];
    let mut img = Image::new(view.width, view.height);
    img.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let i = y * w + x;
                let reach = tiles.reach[tiles.of_pixel(x, y)];
                if lens.radius(reach.0, reach.1) < 0.5 {
                    *px = pinhole.smoothed.pixels[i];
                    continue;
                }
                let seed = hash(i as u32);
                let mut sum = Vec3::ZERO;
                // The samples the image cannot answer, followed through
                // the field together.
                let (mut unknown, mut unknown_samples) = (Vec::new(), Vec::new());
                for s in 0..samples {
                    let (jx, jy) = sample_2d(s, samples, seed);
                    let (a, b) = sample_2d(s, samples, seed ^ 0x5bd1_e995);
                    let u = concentric_disk(a, b);
                    let p = Vec2::new(x as f32 + jx, y as f32 + jy);
                    match follow(&depth, &tiles, &lens, p, u, reach) {
                        Seen::Pixel(at) if !edge(at) => sum += pinhole.centre.pixels[at],
                        _ => {
                            unknown.push(camera.ray(p.x, p.y, u));
                            unknown_samples.push(s);
                        }
                    }
                }
                sum += summed_radiance(field, settings, &unknown, |j| seed ^ unknown_samples[j]);
                *px = sum / samples as f32;
            }
            tally.flush(0, 0);
        });
    img
}

#[cfg(test)]
mod tests {
    use super::{follow, DepthImage, LensShift, Seen, Tiles};
    use crate::scene::View;
    use glam::{Vec2, Vec3};

    fn lens_view(aperture: f32, focus: f32) -> View {
        let mut view = View::look_at("t", Vec3::ZERO, -Vec3::Z, Vec3::Y, 40.0, 100, 80);
        view.aperture_radius = aperture;
        view.focus_distance = focus;
        view
    }

    /// Where the pinhole at the lens centre sees `x`, in pixels.
    fn projected(view: &View, x: Vec3) -> Vec2 {
        let (tan_x, tan_y) = view.tan_half_fov();
        let z = x.dot(view.forward);
        let ndc = Vec2::new(x.dot(view.right()) / z / tan_x, x.dot(view.up) / z / tan_y);
        Vec2::new(
            (ndc.x + 1.0) * 0.5 * view.width as f32,
            (1.0 - ndc.y) * 0.5 * view.height as f32,
        )
    }

    #[test]
    fn a_lens_ray_crosses_the_pinhole_image_as_the_shift_says() {
        let view = lens_view(0.05, 2.0);
        let lens = LensShift::of(&view);
        for (p, u, z) in [
            (Vec2::new(30.5, 20.25), Vec2::new(0.6, -0.3), 0.7),
            (Vec2::new(71.0, 66.5), Vec2::new(-0.2, 0.9), 5.0),
            (Vec2::new(50.0, 40.0), Vec2::new(1.0, 0.0), 2.0),
        ] {
            let (o, d) = view.ray(p.x, p.y, u);
            let x = o + d * ((z - o.dot(view.forward)) / d.dot(view.forward));
            let expected = p + lens.k * u * (1.0 / z - lens.focus);
            let seen = projected(&view, x);
            assert!(
                (seen - expected).length() < 1e-3,
                "{p} {u} {z}: {seen} against {expected}"
            );
        }
    }

    /// A depth image of `near` (inverse depth, primitive 1) left of column
    /// `edge` and `far` (primitive 2) from it on.
    fn step(edge: usize, near: f32, far: f32) -> DepthImage {
        let (w, h) = (100, 80);
        let left = |i: usize| i % w < edge;
        DepthImage {
            w,
            h,
            inv_depth: (0..w * h)
                .map(|i| if left(i) { near } else { far })
                .collect(),
            prim: (0..w * h).map(|i| if left(i) { 1 } else { 2 }).collect(),
        }
    }

    #[test]
    fn a_lens_ray_meets_a_plane_off_focus_where_the_circle_of_confusion_puts_it() {
        // Everything at z = 4, focused at z = 1: the ray meets the plane
        // k u (1/4 - 1) pixels from where it starts.
        let view = lens_view(0.02, 1.0);
        let lens = LensShift::of(&view);
        let depth = step(0, 0.25, 0.25);
        let tiles = Tiles::of(&depth, &lens);
        let p = Vec2::new(50.3, 40.6);
        for u in [Vec2::new(0.7, 0.1), Vec2::new(-0.4, -0.8), Vec2::ZERO] {
            let q = p + lens.k * u * (0.25 - 1.0);
            let at = q.y as usize * 100 + q.x as usize;
            let reach = tiles.reach[tiles.of_pixel(50, 40)];
            assert_eq!(follow(&depth, &tiles, &lens, p, u, reach), Seen::Pixel(at));
        }
    }

    #[test]
    fn a_lens_ray_passing_behind_a_near_edge_is_not_taken_from_the_image() {
        // A near plane (z = 0.5) left of column 50 over a far one in focus
        // (z = 2), lens shift 10 pixels per unit of inverse depth.
        let view = lens_view(0.02, 2.0);
        let lens = LensShift::of(&view);
        let depth = step(50, 2.0, 0.5);
        let tiles = Tiles::of(&depth, &lens);
        let reach = tiles.reach[tiles.of_pixel(48, 40)];
        let p = Vec2::new(48.5, 40.5);
        // From the right of the lens the ray passes the near plane's edge
        // and reaches the far plane where the pinhole sees the near one.
        let right = follow(&depth, &tiles, &lens, p, Vec2::X, reach);
        assert_eq!(right, Seen::Unknown);
        // From the left it meets the near plane.
        match follow(&depth, &tiles, &lens, p, -Vec2::X, reach) {
            Seen::Pixel(at) => assert!(at % 100 < 50, "met column {}", at % 100),
            other => panic!("{other:?}"),
        }
        // Far from the edge on the far plane, in focus: its own pixel.
        let far = Vec2::new(90.5, 40.5);
        let reach = tiles.reach[tiles.of_pixel(90, 40)];
        let own = Seen::Pixel(40 * 100 + 90);
        assert_eq!(follow(&depth, &tiles, &lens, far, Vec2::Y, reach), own);
    }
}
