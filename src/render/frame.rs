//! A frame: each pixel's camera rays through the lens, their first
//! surfaces, the anchored reconstruction of the image from them, and the
//! smoothing of its edges ([`super::edges`]).

use super::anchors::{anchors_around, nearest_among, nearest_radiance, Anchor, Bounce, Met};
use super::defocus::render_defocused;
use super::edges::smooth_edges;
use super::exact::render_cast_layers;
use super::hits::{find, march_in, march_met, surface_epsilon, NO_PRIM, UNKNOWN_SUBFIELD};
use super::lookup::{seen_from_eye, summed_radiance};
use super::order::{bounce_subfield, in_key_order, ordered, Sweep};
use super::paper_lens::render_paper_lens;
use super::{
    FrameCounts, Reconstruction, RenderSettings, Tally, ThinLens, Visibility, MARCH_COUNTS,
};
use crate::field::{FieldGeometry, SurfaceHit};
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::sampling::{concentric_disk, hash, sample_2d};
use crate::scene::View;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// [`render`], also counting what its marches did (zero for the nearest
/// look-up and the paper's lens, which do not march).
pub fn render_counted(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
) -> (Image, FrameCounts) {
    // Counts a caller's own marches left on this thread are not the frame's.
    MARCH_COUNTS.with(|m| m.take());
    let tally = Tally::default();
    let settings = &RenderSettings {
        hide_emitters: settings.hide_emitters || field.build.hide_emitters,
        ..*settings
    };
    let image = match settings.reconstruction {
        Reconstruction::Nearest | Reconstruction::Interpolated => {
            render_pixels(field, view, settings, &tally)
        }
        Reconstruction::Lens => render_paper_lens(field, view, settings),
    };
    (image, tally.total())
}

/// The first surface the eye meets through each pixel's centre (row by
/// row) in the frame `settings` form: for the default pinhole frame, an
/// anchor's march or what a pixel between anchors met; otherwise (every
/// pixel marched, or several samples per pixel) the centre ray's march.
/// `None` for the nearest look-up and the paper's lens, which find no
/// surface. What `vlf render --stats` checks against exact ray casting.
pub fn first_surfaces(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
) -> Option<Vec<Option<SurfaceHit>>> {
    if settings.reconstruction != Reconstruction::Interpolated {
        return None;
    }
    // A frame of several samples per pixel (a thin lens) marches them all.
    let samples = samples_per_pixel(view, settings);
    if settings.march_every_pixel || samples > 1 {
        let geo = &field.geometry;
        let t_min = surface_epsilon(geo);
        let camera = view.rays();
        let (w, h) = (view.width, view.height);
        let hits = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (o, d) = camera.ray((i % w) as f32 + 0.5, (i / w) as f32 + 0.5, Vec2::ZERO);
                find(geo, settings.visibility, o, d, t_min, NO_PRIM).0
            })
            .collect();
        return Some(hits);
    }
    Some(render_anchored(field, view, settings, &Tally::default(), true).1)
}

/// Samples per pixel of a pixel-driven frame: the settings', or where they
/// say 0, 1 for a pinhole and 16 for a thin lens.
pub(super) fn samples_per_pixel(view: &View, settings: &RenderSettings) -> u32 {
    match settings.samples {
        0 if view.aperture_radius > 0.0 => 16,
        0 => 1,
        s => s,
    }
}

pub(super) fn render_pixels(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
) -> Image {
    let (w, h) = (view.width, view.height);
    let samples = samples_per_pixel(view, settings);
    if samples == 1
        && settings.reconstruction == Reconstruction::Interpolated
        && !settings.march_every_pixel
    {
        return render_anchored(field, view, settings, tally, false).0;
    }
    if samples > 1
        && view.aperture_radius > 0.0
        && settings.thin_lens == ThinLens::Traced
        && settings.reconstruction == Reconstruction::Interpolated
        && !settings.march_every_pixel
    {
        return render_defocused(field, view, settings, tally, samples);
    }
    let camera = view.rays();
    let mut img = Image::new(w, h);
    img.pixels
        .par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                *px = pixel_mean(field, &camera, settings, (x as u32, y as u32, w), samples);
            }
            tally.flush(0, 0);
        });
    if samples == 1
        && settings.reconstruction == Reconstruction::Interpolated
        && settings.edge_samples > 0
    {
        // Every pixel marched: its edges are smoothed as the default frame's
        // are (the centre rays marched again to find them).
        let t_min = surface_epsilon(&field.geometry);
        let seen: Vec<Option<SurfaceHit>> = (0..h)
            .into_par_iter()
            .flat_map_iter(|y| {
                let row: Vec<_> = (0..w)
                    .map(|x| {
                        let (o, d) = camera.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO);
                        find(&field.geometry, settings.visibility, o, d, t_min, NO_PRIM).0
                    })
                    .collect();
                tally.flush(0, 0);
                row
            })
            .collect();
        smooth_edges(field, view, settings, &seen, None, &mut img, tally);
    }
    img
}

/// The mean radiance over `samples` rays through pixel `(x, y)` of an
/// image `w` wide (stratified over the pixel and the lens); with exact
/// visibility and the interpolated look-up, their first surfaces cast
/// together ([`summed_radiance`]).
fn pixel_mean(
    field: &LightField,
    camera: &crate::scene::CameraRays,
    settings: &RenderSettings,
    (x, y, w): (u32, u32, u32),
    samples: u32,
) -> Vec3 {
    let seed = hash(y * w + x);
    let ray = |s: u32| {
        let (jx, jy, lens) = if samples == 1 {
            (0.5, 0.5, Vec2::ZERO)
        } else {
            let (u, v) = sample_2d(s, samples, seed);
            let (a, b) = sample_2d(s, samples, seed ^ 0x5bd1_e995);
            (u, v, concentric_disk(a, b))
        };
        camera.ray(x as f32 + jx, y as f32 + jy, lens)
    };
    if settings.reconstruction == Reconstruction::Nearest {
        let mut sum = Vec3::ZERO;
        for s in 0..samples {
            let (o, d) = ray(s);
            sum += nearest_radiance(field, o, d);
        }
        return sum / samples as f32;
    }
    let rays: Vec<(Vec3, Vec3)> = (0..samples).map(ray).collect();
    let sum = summed_radiance(field, settings, &rays, |s| seed ^ s as u32);
    sum / samples as f32
}

/// The default frame (one ray per pixel, interpolated): every second pixel
/// of every second row is an anchor and marched, and the march records the
/// primitives whose samples it met near its ray (the one it hit among them).
/// A pixel between anchors meets the primitives its anchors met exactly and
/// takes the nearest hit; only where they met too many (fine meshes) or it
/// hits none of them although an anchor hit something is it marched. What
/// this can miss is a surface the field shows near none of the anchors'
/// rays: something under two pixels across lying between them, which the
/// field, resolving nothing finer than a cell (about a pixel or more at the
/// default resolutions), barely holds. Shading is per pixel either way;
/// [`RenderSettings::march_every_pixel`] marches them all.
pub(super) fn render_anchored(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
    record: bool,
) -> (Image, Vec<Option<SurfaceHit>>) {
    let (centre, seen) = render_anchored_layers(field, view, settings, tally);
    (centre.smoothed, if record { seen } else { Vec::new() })
}

/// The default frame's image before and after its edges are smoothed.
pub(super) struct AnchoredFrame {
    /// Each pixel's centre ray alone.
    pub(super) centre: Image,
    /// With the pixels on an edge averaged over more rays ([`smooth_edges`]).
    pub(super) smoothed: Image,
}

/// [`render_anchored`]'s images, before and after smoothing edges, and the
/// first surface each pixel's centre ray met.
pub(super) fn render_anchored_layers(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
) -> (AnchoredFrame, Vec<Option<SurfaceHit>>) {
    if settings.visibility == Visibility::Exact {
        return render_cast_layers(field, view, settings, tally);
    }
    let frame = Frame::new(field, view, settings, tally);
    let (w, h) = (view.width, view.height);
    let anchors = frame.anchor_rows(h.div_ceil(2));
    let rows = frame.pixel_rows(&anchors);
    let mut img = Image::new(w, h);
    let mut seen = Vec::with_capacity((w * h) as usize);
    for (row, pixels) in rows.iter().zip(img.pixels.chunks_mut(w as usize)) {
        pixels.copy_from_slice(&row.radiance);
        seen.extend_from_slice(&row.seen);
    }
    let centre = img.clone();
    smooth_edges(
        field,
        view,
        settings,
        &seen,
        Some(&anchors),
        &mut img,
        tally,
    );
    let layers = AnchoredFrame {
        centre,
        smoothed: img,
    };
    (layers, seen)
}

/// What the default frame's passes share: the field, the settings, the
/// camera's rays and the work's tally.
pub(super) struct Frame<'a> {
    pub(super) field: &'a LightField,
    pub(super) settings: &'a RenderSettings,
    pub(super) camera: crate::scene::CameraRays<'a>,
    pub(super) t_min: f32,
    pub(super) w: u32,
    pub(super) h: u32,
    pub(super) tally: &'a Tally,
}

impl<'a> Frame<'a> {
    /// The passes' shared state for `view` of `field`.
    pub(super) fn new(
        field: &'a LightField,
        view: &'a View,
        settings: &'a RenderSettings,
        tally: &'a Tally,
    ) -> Self {
        Frame {
            field,
            settings,
            camera: view.rays(),
            t_min: surface_epsilon(&field.geometry),
            w: view.width,
            h: view.height,
            tally,
        }
    }

    pub(super) fn geo(&self) -> &FieldGeometry {
        &self.field.geometry
    }

    /// The ray through pixel `(x, y)`'s centre.
    #[inline]
    pub(super) fn ray(&self, x: u32, y: u32) -> (Vec3, Vec3) {
        self.camera.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO)
    }

    /// The radiance pixel `(x, y)` sees along `d` at `hit` (found in
    /// subfield `k`).
    #[inline]
    pub(super) fn shaded(
        &self,
        x: u32,
        y: u32,
        d: Vec3,
        hit: Option<SurfaceHit>,
        k: usize,
        bounce: Bounce,
    ) -> Vec3 {
        let seed = hash(y * self.w + x);
        seen_from_eye(self.field, self.settings, d, hit, k, seed, bounce)
    }

    /// The first `rows` rows of anchors ([`Self::anchor_row`]). Where the
    /// frame is [`ordered`], all are marched first, then shaded in the
    /// order of the subfield their bounces read.
    pub(super) fn anchor_rows(&self, rows: u32) -> Vec<Vec<Anchor>> {
        if !ordered(self.geo()) {
            return (0..rows)
                .into_par_iter()
                .map(|b| self.anchor_row(b))
                .collect();
        }
        let across = self.w.div_ceil(2);
        let at = |i: usize| (2 * (i as u32 % across), 2 * (i as u32 / across));
        let marched: Vec<(Option<SurfaceHit>, usize, Met)> = (0..rows)
            .into_par_iter()
            .flat_map_iter(|b| {
                let row: Vec<_> = (0..across)
                    .map(|a| {
                        let (o, d) = self.ray(2 * a, 2 * b);
                        march_met(self.geo(), o, d, self.t_min, NO_PRIM)
                    })
                    .collect();
                self.tally.flush(0, 0);
                row
            })
            .collect();
        let keys: Vec<u32> = (0..marched.len())
            .map(|i| {
                let (x, y) = at(i);
                let (hit, k, _) = &marched[i];
                bounce_subfield(self.geo(), self.ray(x, y).1, hit, *k)
            })
            .collect();
        let shaded = in_key_order(&keys, Sweep::Up, self.tally, |i| {
            let (x, y) = at(i);
            let (hit, k, _) = marched[i];
            self.shaded_anchor(x, y, hit, k)
        });
        let mut anchors =
            marched
                .into_iter()
                .zip(shaded)
                .map(|((hit, _, met), (radiance, bounce))| Anchor {
                    met,
                    hit,
                    bounce,
                    radiance,
                });
        (0..rows)
            .map(|_| anchors.by_ref().take(across as usize).collect())
            .collect()
    }

    /// Row `b` of anchors: pixels `(2a, 2b)`, marched.
    pub(super) fn anchor_row(&self, b: u32) -> Vec<Anchor> {
        let row = (0..self.w.div_ceil(2))
            .map(|a| {
                let (x, y) = (2 * a, 2 * b);
                let (o, d) = self.ray(x, y);
                let (hit, k, met) = march_met(self.geo(), o, d, self.t_min, NO_PRIM);
                let (radiance, bounce) = self.shaded_anchor(x, y, hit, k);
                Anchor {
                    met,
                    hit,
                    bounce,
                    radiance,
                }
            })
            .collect();
        self.tally.flush(0, 0);
        row
    }

    /// The radiance anchor pixel `(x, y)` sees at `hit` (found in subfield
    /// `k`), and what its mirror bounce met.
    fn shaded_anchor(&self, x: u32, y: u32, hit: Option<SurfaceHit>, k: usize) -> (Vec3, Met) {
        let d = self.ray(x, y).1;
        // Unknown (so pixels between march theirs) unless a mirror bounce
        // records what it met.
        let mut bounce = Met {
            overflow: true,
            ..Met::default()
        };
        let radiance = self.shaded(x, y, d, hit, k, Bounce::Record(&mut bounce));
        (radiance, bounce)
    }

    /// Rows `0..h` of pixels ([`Self::pixel_row`]). Where the frame is
    /// [`ordered`], every row's surfaces are found first, then the pixels
    /// between anchors shaded in the order of the subfield their bounces
    /// read.
    pub(super) fn pixel_rows(&self, anchors: &[Vec<Anchor>]) -> Vec<PixelRow> {
        if !ordered(self.geo()) {
            return (0..self.h)
                .into_par_iter()
                .map(|y| self.pixel_row(y, anchors))
                .collect();
        }
        let w = self.w as usize;
        let found: Vec<Option<Found>> = (0..self.h)
            .into_par_iter()
            .flat_map_iter(|y| self.row_found(y, anchors))
            .collect();
        let keys: Vec<u32> = found
            .iter()
            .map(|f| match f {
                Some(f) => bounce_subfield(self.geo(), f.d, &f.hit, f.k),
                None => 0,
            })
            .collect();
        let radiance = in_key_order(&keys, Sweep::Down, self.tally, |i| {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            match &found[i] {
                Some(f) => self.shaded_found(x, y, f),
                None => anchors[(y / 2) as usize][(x / 2) as usize].radiance,
            }
        });
        (0..self.h as usize)
            .map(|y| PixelRow {
                radiance: radiance[y * w..(y + 1) * w].to_vec(),
                seen: (0..w)
                    .map(|x| match &found[y * w + x] {
                        Some(f) => f.hit,
                        None => anchors[y / 2][x / 2].hit,
                    })
                    .collect(),
            })
            .collect()
    }

    /// Row `y` of pixels: the anchors' as they are, every other one from
    /// what its anchors met, each shaded as soon as its surface is found.
    pub(super) fn pixel_row(&self, y: u32, anchors: &[Vec<Anchor>]) -> PixelRow {
        let mut counts = (0, 0);
        let mut row = PixelRow {
            radiance: Vec::with_capacity(self.w as usize),
            seen: Vec::with_capacity(self.w as usize),
        };
        for x in 0..self.w {
            let (radiance, hit) = match self.pixel_found(x, y, anchors, &mut counts) {
                Some(f) => (self.shaded_found(x, y, &f), f.hit),
                None => {
                    let anchor = &anchors[(y / 2) as usize][(x / 2) as usize];
                    (anchor.radiance, anchor.hit)
                }
            };
            row.radiance.push(radiance);
            row.seen.push(hit);
        }
        self.tally.flush(counts.0, counts.1);
        row
    }

    /// The surface each pixel of row `y` sees and how its mirror bounce is
    /// to find its own ([`Self::pixel_found`]).
    fn row_found(&self, y: u32, anchors: &[Vec<Anchor>]) -> Vec<Option<Found>> {
        let mut counts = (0, 0);
        let row = (0..self.w)
            .map(|x| self.pixel_found(x, y, anchors, &mut counts))
            .collect();
        self.tally.flush(counts.0, counts.1);
        row
    }

    /// The surface pixel `(x, y)` sees and how its mirror bounce is to find
    /// its own (`None` for an anchor, which has both), counting into
    /// `(met_pixels, among_tests)` the pixels met among their anchors'
    /// primitives and the primitives tested.
    #[inline(always)]
    fn pixel_found(
        &self,
        x: u32,
        y: u32,
        anchors: &[Vec<Anchor>],
        (met_pixels, among_tests): &mut (u64, u64),
    ) -> Option<Found> {
        if x.is_multiple_of(2) && y.is_multiple_of(2) {
            return None;
        }
        let (geo, w, h) = (self.geo(), self.w, self.h);
        let anchor = |x: u32, y: u32| &anchors[(y / 2) as usize][(x / 2) as usize];
        let (o, d) = self.ray(x, y);
        let around = anchors_around(&anchor, (x, y), (w, h));
        let found = around
            .as_ref()
            .and_then(|a| Met::union(a.iter().map(|a| &a.met)))
            .and_then(|met| {
                *among_tests += met.len as u64;
                nearest_among(geo, &met, o, d, self.t_min, NO_PRIM)
            });
        let (hit, k) = match found {
            Some(hit) => {
                *met_pixels += 1;
                (hit, UNKNOWN_SUBFIELD)
            }
            None => march_in(geo, o, d, self.t_min, NO_PRIM),
        };
        // A mirror bounce between bounces off the same primitive meets what
        // theirs met.
        let bounce = around
            .as_ref()
            .filter(|a| {
                hit.is_some()
                    && a.iter()
                        .all(|a| a.hit.map(|h| h.prim) == hit.map(|h| h.prim))
            })
            .and_then(|a| Met::union(a.iter().map(|a| &a.bounce)));
        Some(Found { d, hit, k, bounce })
    }

    /// The radiance pixel `(x, y)` between anchors sees at what it found.
    fn shaded_found(&self, x: u32, y: u32, f: &Found) -> Vec3 {
        let bounce = match &f.bounce {
            Some(met) => Bounce::Among(met),
            None => Bounce::March,
        };
        self.shaded(x, y, f.d, f.hit, f.k, bounce)
    }
}

/// What a pixel between anchors found: its surface, the subfield it was
/// marched in, and what its mirror bounce is to meet its surface among
/// (`None`: it marches).
struct Found {
    /// The pixel's ray direction.
    d: Vec3,
    hit: Option<SurfaceHit>,
    k: usize,
    bounce: Option<Met>,
}

/// One row of the default frame's pixels.
pub(super) struct PixelRow {
    pub(super) radiance: Vec<Vec3>,
    pub(super) seen: Vec<Option<SurfaceHit>>,
}
