//! Forming images from a propagated field, in constant time per frame.
//!
//! Two eyes:
//! - [`Reconstruction::Lens`]: the paper's section 5. A thin lens (a square planar
//!   polygon) is rasterised into every subfield; each ray striking it carries
//!   the radiance of the segment holding the lens point, is refracted by the
//!   thin-lens formula through the subfield's focal point and accumulated on
//!   the image-plane pixel it reaches.
//! - pixel-driven (default): each pixel's camera ray (pinhole, or thin lens
//!   with lens samples) is looked up in the field, either with the paper's
//!   nearest ray ([`Reconstruction::Nearest`]) or interpolated with depth
//!   correction ([`Reconstruction::Interpolated`]): the surface point the
//!   ray sees is found by marching the ray through the nearest subfield's
//!   cells (and meeting the candidate primitives exactly), then diffuse light
//!   is read from the elements around that point and specular light is
//!   followed through the field again.
//!
//! The cost per pixel or per subfield never depends on the number of objects
//! as such: a march costs one step per cell, or one jump per block of cells
//! whose depth range the ray does not come near, plus a test per
//! T-intersection near the ray in the cells it crosses before its first hit;
//! so it grows only with how much surface lies close to the ray on its way.
//! The look-ups after it stay in memory the march has just read (a curved
//! primitive's elements are read through the subfield walked) or in one
//! fixed subfield per planar primitive, so that neighbouring pixels share
//! cache lines however many objects there are.

use crate::field::{
    bilinear_footprint, floor_i32, FieldGeometry, SurfaceHit, BLOCK, NO_ELEMENT, SAME,
};
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::propagate::{glossy_direction, hash, sample_2d, sample_emitter};
use crate::scene::View;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// How an image is formed from the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Reconstruction {
    /// Pixel-driven: nearest direction, nearest ray (the paper's approximation).
    Nearest,
    /// Pixel-driven: depth-corrected interpolation over neighbouring rays and directions.
    #[default]
    Interpolated,
    /// The paper's eye: a thin lens rasterised into the subfields and an image plane.
    Lens,
}

/// Per-frame settings; none of them needs a rebuild.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image formation.
    pub reconstruction: Reconstruction,
    /// Samples per pixel (pixel area and lens); 0 chooses 1 for a pinhole and 16 for a thin lens.
    pub samples: u32,
    /// How many specular bounces are followed through the field before the
    /// stored radiance is used.
    pub specular_depth: u32,
    /// Samples of a glossy lobe at the first bounce.
    pub glossy_samples: u32,
    /// Lens half-size for the paper eye when the view is a pinhole, in
    /// direction cells seen from the plane in focus.
    pub paper_lens_cells: f32,
    /// March every pixel's ray (and its mirror bounce) through the field,
    /// rather than only every fourth pixel's and meeting the primitives
    /// those met for the pixels between (one ray per pixel, interpolated).
    pub march_every_pixel: bool,
    /// More rays spread over each pixel on an edge (a silhouette against
    /// what lies behind) of the default frame, averaged with its centre
    /// ray's; 0 takes the centre ray alone, as the paper's eye does.
    pub edge_samples: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            reconstruction: Reconstruction::Interpolated,
            samples: 0,
            specular_depth: 2,
            glossy_samples: 8,
            paper_lens_cells: 1.0,
            march_every_pixel: false,
            edge_samples: 4,
        }
    }
}

/// Renders `view` of `field`.
pub fn render(field: &LightField, view: &View, settings: &RenderSettings) -> Image {
    render_counted(field, view, settings).0
}

/// What a frame's marches through the field did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounts {
    /// Rays marched through the field: anchor pixels, pixels between them
    /// that could not be met among their anchors' primitives, and mirror
    /// bounces (or every pixel's rays with [`RenderSettings::march_every_pixel`]).
    pub marches: u64,
    /// Cells those marches stepped through one by one (blocks jumped over
    /// uncounted).
    pub cells: u64,
    /// Samples (T-intersections) they read in those cells.
    pub samples: u64,
    /// Samples whose primitive they met exactly against the ray.
    pub tests: u64,
    /// Pixels whose first surface was met among their anchors' primitives,
    /// without a march.
    pub met_pixels: u64,
    /// Primitives met exactly for pixels between anchors: those their
    /// anchors' marches met, one per pixel where the anchors agree on one
    /// surface, more where a silhouette passes between them.
    pub among_tests: u64,
}

impl FrameCounts {
    fn add(&mut self, o: FrameCounts) {
        self.marches += o.marches;
        self.cells += o.cells;
        self.samples += o.samples;
        self.tests += o.tests;
        self.met_pixels += o.met_pixels;
        self.among_tests += o.among_tests;
    }
}

thread_local! {
    /// What this thread's marches did since its last [`Tally::flush`].
    static MARCH_COUNTS: std::cell::Cell<FrameCounts> = const {
        std::cell::Cell::new(FrameCounts {
            marches: 0,
            cells: 0,
            samples: 0,
            tests: 0,
            met_pixels: 0,
            among_tests: 0,
        })
    };
}

/// A frame's counts, gathered from the threads at the end of each row.
#[derive(Default)]
struct Tally(std::sync::Mutex<FrameCounts>);

impl Tally {
    /// Adds this thread's counts since its last flush, `met_pixels` and
    /// `among_tests`.
    fn flush(&self, met_pixels: u64, among_tests: u64) {
        let mut c = MARCH_COUNTS.with(|m| m.take());
        c.met_pixels += met_pixels;
        c.among_tests += among_tests;
        if let Ok(mut total) = self.0.lock() {
            total.add(c);
        }
    }

    fn total(self) -> FrameCounts {
        self.0.into_inner().unwrap_or_default()
    }
}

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
                march(geo, o, d, t_min)
            })
            .collect();
        return Some(hits);
    }
    Some(render_anchored(field, view, settings, &Tally::default(), true).1)
}

/// Samples per pixel of a pixel-driven frame: the settings', or where they
/// say 0, 1 for a pinhole and 16 for a thin lens.
fn samples_per_pixel(view: &View, settings: &RenderSettings) -> u32 {
    match settings.samples {
        0 if view.aperture_radius > 0.0 => 16,
        0 => 1,
        s => s,
    }
}

fn render_pixels(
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
    let camera = view.rays();
    let mut img = Image::new(w, h);
    img.pixels
        .par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let seed = hash((y as u32) * w + x as u32);
                let mut sum = Vec3::ZERO;
                for s in 0..samples {
                    let (jx, jy, lens) = if samples == 1 {
                        (0.5, 0.5, Vec2::ZERO)
                    } else {
                        let (u, v) = sample_2d(s, samples, seed);
                        let (a, b) = sample_2d(s, samples, seed ^ 0x5bd1_e995);
                        (u, v, concentric_disk(a, b))
                    };
                    let (o, d) = camera.ray(x as f32 + jx, y as f32 + jy, lens);
                    sum += if settings.reconstruction == Reconstruction::Nearest {
                        nearest_radiance(field, o, d)
                    } else {
                        interpolated_radiance(field, o, d, 0, settings, seed ^ s)
                    };
                }
                *px = sum / samples as f32;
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
                        march(&field.geometry, o, d, t_min)
                    })
                    .collect();
                tally.flush(0, 0);
                row
            })
            .collect();
        smooth_edges(field, view, settings, &seen, &mut img, tally);
    }
    img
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
fn render_anchored(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
    record: bool,
) -> (Image, Vec<Option<SurfaceHit>>) {
    let geo = &field.geometry;
    let t_min = surface_epsilon(geo);
    let (w, h) = (view.width, view.height);
    let camera = view.rays();
    let ray = |x: u32, y: u32| camera.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO);
    let seed = |x: u32, y: u32| hash(y * w + x);
    let shaded = |x: u32, y: u32, d: Vec3, hit: Option<SurfaceHit>, k: usize, bounce: Bounce| {
        hit.map_or(Vec3::ZERO, |hit| {
            shade(field, d, &hit, k, 0, settings, seed(x, y), bounce)
        })
    };
    // Pass 1: the anchors, at even x and even y.
    let (aw, ah) = (w.div_ceil(2), h.div_ceil(2));
    let anchors: Vec<Vec<Anchor>> = (0..ah)
        .into_par_iter()
        .map(|b| {
            let row = (0..aw)
                .map(|a| {
                    let (x, y) = (2 * a, 2 * b);
                    let (o, d) = ray(x, y);
                    let (hit, k, met) = march_met(geo, o, d, t_min, NO_PRIM);
                    // Unknown (so pixels between march theirs) unless a
                    // mirror bounce records what it met.
                    let mut bounce = Met {
                        overflow: true,
                        ..Met::default()
                    };
                    let radiance = shaded(x, y, d, hit, k, Bounce::Record(&mut bounce));
                    Anchor {
                        met,
                        hit,
                        bounce,
                        radiance,
                    }
                })
                .collect();
            tally.flush(0, 0);
            row
        })
        .collect();
    // Pass 2: every other pixel, from what its anchors met.
    let mut img = Image::new(w, h);
    let rows: Vec<Vec<Option<SurfaceHit>>> = img
        .pixels
        .par_chunks_mut(w as usize)
        .zip(0..h)
        .map(|(row, y)| {
            let (mut met_pixels, mut among_tests) = (0, 0);
            let mut seen = Vec::with_capacity(w as usize);
            for (px, x) in row.iter_mut().zip(0..w) {
                let anchor = |x: u32, y: u32| &anchors[(y / 2) as usize][(x / 2) as usize];
                if x % 2 == 0 && y % 2 == 0 {
                    *px = anchor(x, y).radiance;
                    seen.push(anchor(x, y).hit);
                    continue;
                }
                let (o, d) = ray(x, y);
                let around = anchors_around(&anchor, (x, y), (w, h));
                let found = around
                    .as_ref()
                    .and_then(|a| Met::union(a.iter().map(|a| &a.met)))
                    .and_then(|met| {
                        among_tests += met.len as u64;
                        nearest_among(geo, &met, o, d, t_min, NO_PRIM)
                    });
                let (hit, k) = match found {
                    Some(hit) => {
                        met_pixels += 1;
                        (hit, UNKNOWN_SUBFIELD)
                    }
                    None => march_in(geo, o, d, t_min, NO_PRIM),
                };
                // A mirror bounce between bounces off the same primitive
                // meets what theirs met.
                let bounce = around
                    .as_ref()
                    .filter(|a| {
                        hit.is_some()
                            && a.iter()
                                .all(|a| a.hit.map(|h| h.prim) == hit.map(|h| h.prim))
                    })
                    .and_then(|a| Met::union(a.iter().map(|a| &a.bounce)));
                let bounce = match &bounce {
                    Some(met) => Bounce::Among(met),
                    None => Bounce::March,
                };
                *px = shaded(x, y, d, hit, k, bounce);
                seen.push(hit);
            }
            tally.flush(met_pixels, among_tests);
            seen
        })
        .collect();
    let seen = rows.concat();
    smooth_edges(field, view, settings, &seen, &mut img, tally);
    (img, if record { seen } else { Vec::new() })
}

/// How much the luminances of two neighbouring pixels that see different
/// primitives must differ, relative to the brighter, for both to be
/// averaged over several rays across the pixel ([`smooth_edges`]).
const EDGE_CONTRAST: f32 = 0.25;

/// How much the luminances of two neighbouring pixels must differ,
/// relative to the brighter, for both to be averaged over several rays
/// even where they see one primitive (a shadow's or a shading normal's
/// terminator within a triangle).
const SHADOW_CONTRAST: f32 = 0.5;

/// Averages each pixel on an edge (a neighbour, left, right, above or
/// below, sees another primitive or none, and their luminances differ by
/// more than [`EDGE_CONTRAST`]) over its centre ray and
/// `settings.edge_samples` more spread over the pixel (stratified), as a
/// path tracer's pixel filter does: one ray at the centre aliases a
/// silhouette against what lies behind into a staircase of wrong pixels.
fn smooth_edges(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    seen: &[Option<SurfaceHit>],
    img: &mut Image,
    tally: &Tally,
) {
    let geo = &field.geometry;
    let t_min = surface_epsilon(geo);
    let (w, h) = (view.width as usize, view.height as usize);
    let camera = view.rays();
    let luminance = |v: Vec3| v.dot(Vec3::new(0.2126, 0.7152, 0.0722));
    let centre = img.pixels.clone();
    let prim = |i: usize| seen[i].map(|hit| hit.prim);
    let edge = |x: usize, y: usize| {
        let i = y * w + x;
        let here = luminance(centre[i]);
        let neighbours = [
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
        ];
        neighbours.into_iter().flatten().any(|j| {
            let there = luminance(centre[j]);
            let contrast = (here - there).abs();
            (prim(j) != prim(i) && contrast > EDGE_CONTRAST * here.max(there))
                || contrast > SHADOW_CONTRAST * here.max(there)
        })
    };
    let samples = settings.edge_samples;
    if samples == 0 {
        return;
    }
    img.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate().filter(|&(x, _)| edge(x, y)) {
                let seed = hash((y * w + x) as u32);
                let mut sum = *px;
                for s in 0..samples {
                    let (u, v) = sample_2d(s, samples, seed);
                    let (o, d) = camera.ray(x as f32 + u, y as f32 + v, Vec2::ZERO);
                    let (hit, k) = march_in(geo, o, d, t_min, NO_PRIM);
                    if let Some(hit) = hit {
                        sum += shade(
                            field,
                            d,
                            &hit,
                            k,
                            0,
                            settings,
                            hash(seed ^ s),
                            Bounce::March,
                        );
                    }
                }
                *px = sum / (samples + 1) as f32;
            }
            tally.flush(0, 0);
        });
}

/// What an anchor pixel's march found.
struct Anchor {
    /// What its march met.
    met: Met,
    /// The surface it hit.
    hit: Option<SurfaceHit>,
    /// What its mirror bounce's march met.
    bounce: Met,
    radiance: Vec3,
}

/// How many primitives a march records meeting.
const MET: usize = 6;

/// The primitives whose samples a march tested against its ray, in order,
/// without repeats; `overflow` when there were more than [`MET`]; `hit`
/// when it hit one.
#[derive(Debug, Clone, Copy, Default)]
struct Met {
    prims: [u32; MET],
    len: u8,
    overflow: bool,
    hit: bool,
}

/// How a mirror bounce's ray finds its surface.
enum Bounce<'a> {
    /// Marched.
    March,
    /// Marched, recording what the march met.
    Record(&'a mut Met),
    /// Among the primitives the bounces of neighbouring rays met.
    Among(&'a Met),
}

impl Met {
    /// Records `prim`, saying where it is held (`None` once overflowed).
    #[inline]
    fn add(&mut self, prim: u32) -> Option<usize> {
        let len = self.len as usize;
        if let Some(slot) = self.prims[..len].iter().position(|&p| p == prim) {
            return Some(slot);
        }
        if len == MET {
            self.overflow = true;
            None
        } else {
            self.prims[len] = prim;
            self.len += 1;
            Some(len)
        }
    }

    /// Moves `prim` to the front, keeping the others' order (or puts it
    /// there, where there is room).
    fn lead(&mut self, prim: u32) {
        let len = self.len as usize;
        match self.prims[..len].iter().position(|&p| p == prim) {
            Some(i) => self.prims[..=i].rotate_right(1),
            None if len < MET => {
                self.prims[..=len].rotate_right(1);
                self.prims[0] = prim;
                self.len += 1;
            }
            None => {}
        }
    }

    fn as_slice(&self) -> &[u32] {
        &self.prims[..self.len as usize]
    }

    /// What all of `mets` met together (`None` when too much).
    fn union<'a>(mets: impl IntoIterator<Item = &'a Met>) -> Option<Met> {
        let mut all = Met::default();
        for m in mets {
            if m.overflow {
                return None;
            }
            all.hit |= m.hit;
            for &p in m.as_slice() {
                all.add(p);
            }
        }
        (!all.overflow).then_some(all)
    }
}

/// The first surface along ray `(o, d)` beyond `t_min` among the primitives
/// of `met`, met exactly (`Some(None)`: nothing, as the rays that met them
/// saw nothing), or `None` where a march must tell: none of them is hit
/// although one of those rays hit something.
fn nearest_among(
    geo: &FieldGeometry,
    met: &Met,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> Option<Option<SurfaceHit>> {
    let mut best: Option<SurfaceHit> = None;
    for &seed in met.as_slice().iter().filter(|&&p| p != leaving) {
        // A triangle of the surface already met, whose plane the ray meets
        // within a cell beyond that hit, would be walked to the same place
        // (one met before it may be a face across an edge, nearer).
        if best.is_some_and(|b| {
            geo.surfaces[b.prim as usize] == geo.surfaces[seed as usize]
                && !geo.mesh[seed as usize].alone()
                && plane_distance(geo, seed, o, d)
                    .is_some_and(|t| t >= b.t - 1e-6 && t - b.t < geo.grid.h)
        }) {
            continue;
        }
        // Ties (a ray along two surfaces' edge) go to the first primitive.
        let t_max = best.map_or(f32::INFINITY, |b| b.t + 1e-6);
        let hit = meet_surface(geo, seed, o, d, t_min, t_max).filter(|&(p, _)| p != leaving);
        if let Some((prim, t)) =
            hit.filter(|&(p, t)| best.is_none_or(|b| t < b.t - 1e-6 || p < b.prim))
        {
            best = Some(SurfaceHit {
                t,
                point: o + d * t,
                prim,
            });
        }
    }
    match best {
        Some(hit) => Some(Some(hit)),
        None if !met.hit => Some(None),
        None => None,
    }
}

/// The anchors around pixel `(x, y)` (left-right, above-below or the four
/// corners; two are repeated to fill four), or `None` at the image's edge
/// where one is missing.
fn anchors_around<'a>(
    anchor: &impl Fn(u32, u32) -> &'a Anchor,
    (x, y): (u32, u32),
    (w, h): (u32, u32),
) -> Option<[&'a Anchor; 4]> {
    let (x0, x1) = if x % 2 == 0 { (x, x) } else { (x - 1, x + 1) };
    let (y0, y1) = if y % 2 == 0 { (y, y) } else { (y - 1, y + 1) };
    (x1 < w && y1 < h).then(|| {
        [
            anchor(x0, y0),
            anchor(x1, y0),
            anchor(x0, y1),
            anchor(x1, y1),
        ]
    })
}

/// Shirley-Chiu mapping of the unit square onto the unit disk.
fn concentric_disk(u: f32, v: f32) -> Vec2 {
    let a = 2.0 * u - 1.0;
    let b = 2.0 * v - 1.0;
    if a == 0.0 && b == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, std::f32::consts::FRAC_PI_4 * (b / a))
    } else {
        (
            b,
            std::f32::consts::FRAC_PI_2 - std::f32::consts::FRAC_PI_4 * (a / b),
        )
    };
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// The paper's look-up: nearest direction, nearest ray through the eye, and
/// the radiance of the T-intersection that sends light towards it.
pub fn nearest_radiance(field: &LightField, o: Vec3, d: Vec3) -> Vec3 {
    let geo = &field.geometry;
    let oriented = geo.directions.nearest(d);
    let k = oriented.index as usize;
    let w = geo.directions.get(k).w;
    // The ray's address: where it crosses the subfield's base plane (through
    // the grid centre, normal to w), rounded to the nearest ray.
    let z = (o - geo.grid.center).dot(w);
    let cross = o - d * (z / d.dot(w));
    let (i, j) = geo.nearest_cell(k, cross);
    let sub = &geo.subfields[k];
    let Some(range) = sub.ray(i, j) else {
        return Vec3::ZERO;
    };
    // Depths ascend along the ray: a bisection, so that deep rays (many
    // objects) cost only a few reads more.
    let found = if !oriented.flipped {
        sub.first_deeper(range, z)
    } else {
        sub.last_shallower(range, z)
    };
    match found {
        // It must send light back along the ray, towards the eye.
        Some(t) if (sub.prim(t) & SAME != 0) == oriented.flipped => field.radiance_out(k, t),
        _ => Vec3::ZERO,
    }
}

/// Finds the first surface along ray `(o, d)` (unit `d`) beyond `t_min` by
/// marching through the cells of the nearest subfield and meeting each
/// candidate primitive exactly. Cost is bounded by the cells crossed.
pub fn march(geo: &FieldGeometry, o: Vec3, d: Vec3, t_min: f32) -> Option<SurfaceHit> {
    march_in(geo, o, d, t_min, NO_PRIM).0
}

/// How far a ray must travel before it can meet a surface, and how far a
/// bounce's origin is lifted off the surface it leaves.
#[inline]
fn surface_epsilon(geo: &FieldGeometry) -> f32 {
    1e-4 * geo.grid.radius
}

/// A hit not found by marching: [`shade`] reads a curved surface's
/// elements through the subfield nearest the ray, found only if its
/// irradiance map cannot answer.
const UNKNOWN_SUBFIELD: usize = usize::MAX;

/// No primitive (a ray leaving none).
const NO_PRIM: u32 = u32::MAX;

/// The primitive a ray leaving `hit` cannot meet again (a flat one, or a
/// sphere seen from outside, both convex towards the ray), or [`NO_PRIM`].
fn left_behind(geo: &FieldGeometry, hit: &SurfaceHit) -> u32 {
    // (an outward sphere's radius is positive in `FieldGeometry::spheres`)
    let convex =
        geo.planes[hit.prim as usize] != glam::Vec4::ZERO || geo.spheres[hit.prim as usize].w > 0.0;
    if convex {
        hit.prim
    } else {
        NO_PRIM
    }
}

/// [`march`], also saying which subfield it walked, never meeting
/// primitive `leaving` (the one the ray leaves, or [`NO_PRIM`]).
fn march_in(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> (Option<SurfaceHit>, usize) {
    let (hit, k, _) = march_met(geo, o, d, t_min, leaving);
    (hit, k)
}

/// [`march_in`], also giving its record: the primitives whose samples it
/// tested, and whether it hit one.
fn march_met(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
) -> (Option<SurfaceHit>, usize, Met) {
    let mut work = FrameCounts {
        marches: 1,
        ..FrameCounts::default()
    };
    let mut met = Met::default();
    let (hit, k) = march_counting(geo, o, d, t_min, leaving, &mut met, &mut work);
    met.hit = hit.is_some();
    if let Some(h) = &hit {
        // The primitive hit first: on a mesh, the pixels between anchors
        // walk from it (a step or two) before the samples' triangles.
        met.lead(h.prim);
    }
    MARCH_COUNTS.with(|m| {
        let mut c = m.get();
        c.add(work);
        m.set(c);
    });
    (hit, k, met)
}

/// [`march_met`], counting its work into `work`.
fn march_counting(
    geo: &FieldGeometry,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
    met: &mut Met,
    work: &mut FrameCounts,
) -> (Option<SurfaceHit>, usize) {
    let grid = &geo.grid;
    let oriented = geo.directions.nearest(d);
    let k = oriented.index as usize;
    let dir = geo.directions.get(k);
    let sub = &geo.subfields[k];
    // Clip the ray to the bounding sphere.
    let oc = o - grid.center;
    let b = oc.dot(d);
    let c = oc.length_squared() - grid.radius * grid.radius;
    let disc = b * b - c;
    if disc <= 0.0 {
        return (None, k);
    }
    let sq = disc.sqrt();
    let (t_in, t_out) = ((-b - sq).max(t_min), -b + sq);
    if t_in >= t_out {
        return (None, k);
    }
    // From far away (an eye at 1e20), walk from where the ray enters the
    // bounding sphere: the walk below is in f32 about the origin, and the
    // cells of a far origin rounded to garbage (billions of them to walk).
    if oc.length_squared() > (FAR_RADII * grid.radius).powi(2) {
        let entry = o + d * t_in;
        if (entry - grid.center).length_squared() > (2.0 * grid.radius).powi(2) {
            // Too far for f32 to place the ray near the scene at all.
            return (None, k);
        }
        let (hit, k) = march_counting(geo, entry, d, 0.0, leaving, met, work);
        return (hit.map(|h| SurfaceHit { t: t_in + h.t, ..h }), k);
    }
    let f0 = grid.to_frame(dir, o);
    let dv = Vec3::new(d.dot(dir.a), d.dot(dir.b), d.dot(dir.w));
    // Cell-space DDA (`Grid::cell_coord` with one division for all).
    let inv_h = 1.0 / grid.h;
    let u0 = Vec2::new(
        (f0.x + dv.x * t_in + grid.radius) * inv_h,
        (f0.y + dv.y * t_in + grid.radius) * inv_h,
    );
    let du = Vec2::new(dv.x, dv.y) * inv_h;
    let mut cell = (floor_i32(u0.x), floor_i32(u0.y));
    let step = (
        if du.x >= 0.0 { 1 } else { -1 },
        if du.y >= 0.0 { 1 } else { -1 },
    );
    // Time per cell along each axis (infinite for an axis the ray keeps).
    let inv = Vec2::new(
        if du.x != 0.0 { grid.h / dv.x } else { 0.0 },
        if du.y != 0.0 { grid.h / dv.y } else { 0.0 },
    );
    let next_boundary = |c: i32, s: i32| (c + (s > 0) as i32) as f32;
    let mut t_next = Vec2::new(
        if du.x != 0.0 {
            t_in + (next_boundary(cell.0, step.0) - u0.x) * inv.x
        } else {
            f32::INFINITY
        },
        if du.y != 0.0 {
            t_in + (next_boundary(cell.1, step.1) - u0.y) * inv.y
        } else {
            f32::INFINITY
        },
    );
    let t_delta = Vec2::new(
        if du.x != 0.0 {
            inv.x.abs()
        } else {
            f32::INFINITY
        },
        if du.y != 0.0 {
            inv.y.abs()
        } else {
            f32::INFINITY
        },
    );
    let inv_dz = if dv.z.abs() > 1e-6 { 1.0 / dv.z } else { 0.0 };
    let margin = 2.0 * grid.h;
    let z_margin = 2.0 * grid.h;
    let steep_margin = STEEP_DEPTH_CELLS * grid.h;
    // How far along the ray a sample's crossing may lie outside its cell
    // and still pass the exact hit's test below (within a cell of the
    // cell's edges): where a surface ends (a corner), the column the ray
    // meets it in may hold no sample of it, its neighbour's does.
    let reach = t_delta.x.min(t_delta.y).clamp(margin, REACH_CELLS * grid.h);
    // The stored rectangle: cells outside it hold nothing, and a ray outside
    // it on a side it moves away from never comes back.
    let (ia, ib) = (sub.i0, sub.i0 + sub.cols as i32 - 1);
    let (ja, jb) = (sub.j0, sub.j0 + sub.rows as i32 - 1);
    let bs = BLOCK as i32;
    let mut best: Option<SurfaceHit> = None;
    // Per slot of `met`, whether its primitive's meeting was refused for a
    // reason that holds for all its samples.
    let mut refused: u8 = 0;
    let mut t_enter = t_in;
    // Whether `best` lies on a rectangle's plane beyond its edges.
    let mut best_beyond_edge = false;
    // The nearest meeting with a rectangle's plane refused just beyond its
    // edges: its distance and point.
    let mut edge_miss: Option<(f32, Vec3)> = None;
    let best = 'walk: loop {
        let t_exit = if t_next.x < t_next.y {
            t_next.x
        } else {
            t_next.y
        };
        let t_exit = if t_exit < t_out { t_exit } else { t_out };
        let mut jump = None;
        if cell.0 < ia || cell.0 > ib || cell.1 < ja || cell.1 > jb {
            if (cell.0 < ia && du.x <= 0.0)
                || (cell.0 > ib && du.x >= 0.0)
                || (cell.1 < ja && du.y <= 0.0)
                || (cell.1 > jb && du.y >= 0.0)
            {
                break 'walk best;
            }
        } else {
            // Depths the ray spans in this cell (with margins), in order.
            let (za, zb) = (
                f0.z + dv.z * (t_enter - margin),
                f0.z + dv.z * (t_exit + margin),
            );
            let (zlo, zhi) = if dv.z >= 0.0 { (za, zb) } else { (zb, za) };
            let (za0, zb0) = (f0.z + dv.z * t_enter, f0.z + dv.z * t_exit);
            // Skip the cell when its block holds no surface near those depths
            // (one small look-up instead of the cell's lists).
            let block = sub.block_range(cell.0, cell.1);
            let near = block.is_some_and(|(lo, hi)| zhi >= lo - z_margin && zlo <= hi + z_margin);
            if let (false, Some((lo, hi))) = (near, block) {
                // The depth along the ray is monotone: the next cells of this
                // block fail the same test until the ray's far end reaches the
                // block's depths (a little before, for rounding), or all of
                // them once its near end has passed them. Jump there, or to
                // where the ray leaves the block.
                let until = if dv.z > 0.0 && zlo <= hi + z_margin {
                    (lo - z_margin - f0.z) * inv_dz - margin - 1e-2 * grid.h
                } else if dv.z < 0.0 && zhi >= lo - z_margin {
                    (hi + z_margin - f0.z) * inv_dz - margin - 1e-2 * grid.h
                } else {
                    f32::INFINITY
                };
                let edge = |c: i32, a: i32, s: i32| {
                    let first = a + (c - a) / bs * bs;
                    (first + if s > 0 { bs } else { 0 }) as f32
                };
                let leave_x = if du.x != 0.0 {
                    t_in + (edge(cell.0, ia, step.0) - u0.x) * inv.x
                } else {
                    f32::INFINITY
                };
                let leave_y = if du.y != 0.0 {
                    t_in + (edge(cell.1, ja, step.1) - u0.y) * inv.y
                } else {
                    f32::INFINITY
                };
                let to = until.min(leave_x).min(leave_y);
                if to > t_exit {
                    jump = Some(to);
                }
            }
            work.cells += 1;
            // The ray's own column, then (at a rim) its eight
            // neighbours': where the ray crosses a surface within a cell of
            // that surface's edge or silhouette, the column of the crossing
            // may hold no sample of it (its centre ray passes the surface
            // by), while a neighbouring column's does.
            let columns = match near {
                false => 0,
                true if geo.is_rim(k, cell.0, cell.1) => NEIGHBOURHOOD.len(),
                true => 1,
            };
            // The mesh surfaces the ray's own column holds near its depths:
            // a neighbour's triangle of one of them, near the same depth,
            // would be walked to where the own column's is.
            let mut own_meshes = [(u32::MAX, 0.0f32); OWN_MESHES];
            for (c, &(di, dj)) in NEIGHBOURHOOD[..columns].iter().enumerate() {
                let own = c == 0;
                let column = (cell.0 + di, cell.1 + dj);
                let range = sub.ray(column.0, column.1);
                for t in range
                    .map(|r| sub.window(r, zlo - steep_margin, zhi + steep_margin))
                    .unwrap_or(0..0)
                {
                    // Depths ascend along the list: past the widest window, done.
                    work.samples += 1;
                    let z = sub.depth(t);
                    if z > zhi + steep_margin {
                        break;
                    }
                    if z < zlo - steep_margin {
                        continue;
                    }
                    // Depth of the camera ray where it would meet this surface sample.
                    let tz = if inv_dz != 0.0 {
                        (z - f0.z) * inv_dz
                    } else {
                        t_enter
                    };
                    let outside = tz < t_enter - reach || tz > t_exit + reach;
                    let prim_id = sub.prim(t) & !SAME;
                    if prim_id == leaving {
                        continue;
                    }
                    if outside && !steep_sample(geo, dir, column, z, prim_id, (za0, zb0)) {
                        continue;
                    }
                    if !geo.mesh[prim_id as usize].alone() {
                        let surface = geo.surfaces[prim_id as usize];
                        if own {
                            if let Some(free) = own_meshes.iter_mut().find(|m| m.0 == u32::MAX) {
                                *free = (surface, z);
                            }
                        } else if own_meshes.iter().any(|&(s, zo)| {
                            s == surface && (z - zo).abs() <= mesh_layer_gap(geo, dir, prim_id)
                        }) {
                            continue;
                        }
                    }
                    // The ray meets a primitive at the same place whichever of
                    // its samples led here: once it is the nearest hit, or its
                    // meeting has been refused for a reason no sample changes
                    // (missed, behind the ray, beyond the nearest), its other
                    // samples need no test.
                    let slot = met.add(prim_id);
                    if best.as_ref().is_some_and(|b| b.prim == prim_id)
                        || slot.is_some_and(|s| refused & (1 << s) != 0)
                    {
                        continue;
                    }
                    let refuse = |refused: &mut u8| {
                        if let Some(s) = slot {
                            *refused |= 1 << s;
                        }
                    };
                    work.tests += 1;
                    let plane = geo.planes[prim_id as usize];
                    let mut beyond_edge = false;
                    // The primitive met: this sample's, or the one a walk over
                    // its mesh reached (at `th_walked`).
                    let mut hit_prim = prim_id;
                    let mut th_walked = None;
                    let th = if plane != glam::Vec4::ZERO {
                        let n = plane.truncate();
                        let th = (plane.w - n.dot(o)) / n.dot(d);
                        // A rectangle has no neighbour to hand over to at its
                        // edges: its plane counts only up to half a cell beyond them.
                        if let crate::primitive::PrimKind::Quad {
                            origin,
                            edge_u,
                            edge_v,
                        } = geo.primitives[prim_id as usize].kind
                        {
                            // In units of edge length: rel . e / |e|^2 within
                            // [-h / 2|e|, 1 + h / 2|e|], multiplied through by |e|^2.
                            let rel = o + d * th - origin;
                            let (qu, qv) = (edge_u.length_squared(), edge_v.length_squared());
                            let (mu, mv) = (0.5 * grid.h * qu.sqrt(), 0.5 * grid.h * qv.sqrt());
                            let (au, av) = (rel.dot(edge_u), rel.dot(edge_v));
                            let (mu, mv) = if own { (mu, mv) } else { (0.0, 0.0) };
                            if au < -mu || au > qu + mu || av < -mv || av > qv + mv {
                                if !own {
                                    // (Only its own column's samples take a
                                    // rectangle beyond its edges.)
                                    continue;
                                }
                                // Just beyond the edge, a corner: the surface the
                                // ray meets there may be held by the next column.
                                let (nu, nv) = (EDGE_CELLS * mu, EDGE_CELLS * mv);
                                let near_edge =
                                    au >= -nu && au <= qu + nu && av >= -nv && av <= qv + nv;
                                if near_edge && edge_miss.is_none_or(|(t, _)| th < t) {
                                    edge_miss = Some((th, o + d * th));
                                }
                                refuse(&mut refused);
                                continue;
                            }
                            beyond_edge = au < 0.0 || au > qu || av < 0.0 || av > qv;
                        } else if let crate::primitive::PrimKind::Triangle {
                            corners: [a, b, c],
                            ..
                        } = geo.primitives[prim_id as usize].kind
                        {
                            // Within the triangle, up to `TRIANGLE_MARGIN` cells
                            // beyond its edges; beyond them, the mesh is walked
                            // to the triangle the ray crosses (in a dense mesh
                            // that one is often sampled by no ray near this one),
                            // and a triangle steep to the subfield (a mesh's
                            // silhouette) has its plane reach far beyond it
                            // within one cell.
                            let p = o + d * th;
                            let margin = TRIANGLE_MARGIN * grid.h;
                            // (A surface crossed beyond the nearest hit so far
                            // by more than a cell is not walked to.)
                            let beyond_best = best.as_ref().is_some_and(|b| th > b.t + grid.h);
                            if !crate::primitive::triangle_holds(a, b, c, p, margin) {
                                if beyond_best {
                                    refuse(&mut refused);
                                    continue;
                                }
                                match walk_to_crossing(geo, prim_id, o, d) {
                                    Some((found, t)) if found != leaving => {
                                        met.add(found);
                                        hit_prim = found;
                                        th_walked = Some(t);
                                    }
                                    _ => {
                                        refuse(&mut refused);
                                        continue;
                                    }
                                }
                            }
                        }
                        th_walked.unwrap_or(th)
                    } else {
                        // A sphere: the first crossing along the camera ray (its
                        // side need not be the one this subfield's bit records,
                        // near the silhouette the two differ).
                        match meet(geo, prim_id, o, d, t_min, f32::INFINITY) {
                            Some(th) => th,
                            None => {
                                refuse(&mut refused);
                                continue;
                            }
                        }
                    };
                    if th.is_nan() || th <= t_min || best.as_ref().is_some_and(|b| th > b.t + 1e-6)
                    {
                        refuse(&mut refused);
                        continue;
                    }
                    // The exact hit must lie in (or next to) this cell's column,
                    // near the depth the field recorded there.
                    let p = o + d * th;
                    let fp = grid.to_frame(dir, p);
                    if (fp.x - grid.cell_centre(cell.0)).abs() > 1.5 * grid.h
                        || (fp.y - grid.cell_centre(cell.1)).abs() > 1.5 * grid.h
                    {
                        continue;
                    }
                    // |dz| within 1.5 h (1 + 2 tan), multiplied through by cos.
                    let ng = front_normal(geo, hit_prim, p);
                    let cos = ng.dot(dir.w).abs().max(0.05);
                    let sin = (1.0 - cos * cos).max(0.0).sqrt();
                    // (A neighbour's sample lies up to a diagonal further off.)
                    let cells = if own { 1.5 } else { 3.0 };
                    if (fp.z - sub.depth(t)).abs() * cos > cells * grid.h * (cos + 2.0 * sin) {
                        continue;
                    }
                    let facing = ng.dot(d) < 0.0;
                    let better = match &best {
                        None => true,
                        // A tie (a ray along two surfaces' edge): the one facing
                        // the ray, else the first primitive, as exact ray casting.
                        Some(b) => {
                            th < b.t - 1e-6
                                || (th - b.t).abs() <= 1e-6 && {
                                    let best_facing =
                                        front_normal(geo, b.prim, b.point).dot(d) < 0.0;
                                    (facing && !best_facing)
                                        || (facing == best_facing && hit_prim < b.prim)
                                }
                        }
                    };
                    if better {
                        best_beyond_edge = beyond_edge;
                        best = Some(SurfaceHit {
                            t: th,
                            point: p,
                            prim: hit_prim,
                        });
                    }
                }
            }
        }
        if let Some(b) = &best {
            if b.t <= t_exit {
                break 'walk best;
            }
        }
        if t_exit >= t_out {
            break 'walk best;
        }
        t_enter = t_exit;
        if let Some(to) = jump {
            // Nothing in the cells passed over; restart the walk at `to`.
            if to >= t_out || best.as_ref().is_some_and(|b| b.t <= to) {
                break 'walk best;
            }
            t_enter = to;
            let u = u0 + du * (to - t_in);
            cell = (floor_i32(u.x), floor_i32(u.y));
            if du.x != 0.0 {
                t_next.x = t_in + (next_boundary(cell.0, step.0) - u0.x) * inv.x;
            }
            if du.y != 0.0 {
                t_next.y = t_in + (next_boundary(cell.1, step.1) - u0.y) * inv.y;
            }
            // Rounding may land in a cell the ray leaves before `to`: walk
            // on, so that every jump ends strictly later than the last.
            while t_next.x.min(t_next.y) <= to {
                if t_next.x < t_next.y {
                    cell.0 += step.0;
                    t_next.x += t_delta.x;
                } else {
                    cell.1 += step.1;
                    t_next.y += t_delta.y;
                }
            }
        } else if t_next.x < t_next.y {
            cell.0 += step.0;
            t_next.x += t_delta.x;
        } else {
            cell.1 += step.1;
            t_next.y += t_delta.y;
        }
    };
    // Where the march's answer is doubtful at a rectangle's edge, the
    // columns around it tell.
    let around = match &best {
        Some(hit) if best_beyond_edge => Some(hit.point),
        Some(hit) => edge_miss
            .filter(|&(t, _)| t < hit.t && front_normal(geo, hit.prim, hit.point).dot(d) >= 0.0)
            .map(|(_, p)| p),
        None => edge_miss.map(|(_, p)| p),
    };
    match around {
        Some(p) => (nearer_beside(geo, k, o, d, t_min, leaving, p, best, met), k),
        None => (best, k),
    }
}

/// The first surface among those the field holds around point `p` (on the
/// ray, at a rectangle's edge) that the ray meets before `best`. A march
/// allows a rectangle's plane half a cell beyond its edges, so that
/// surfaces meeting at a convex edge leave no gap; at a concave edge (two
/// walls' corner) the column the ray crosses may hold only the plane it
/// overshoots, or none it meets, while the next columns hold the wall the
/// ray really meets.
#[allow(clippy::too_many_arguments)]
fn nearer_beside(
    geo: &FieldGeometry,
    k: usize,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    leaving: u32,
    p: Vec3,
    mut best: Option<SurfaceHit>,
    met: &mut Met,
) -> Option<SurfaceHit> {
    let grid = &geo.grid;
    let dir = geo.directions.get(k);
    let sub = &geo.subfields[k];
    let f = grid.to_frame(dir, p);
    let (i, j) = (
        floor_i32(grid.cell_coord(f.x)),
        floor_i32(grid.cell_coord(f.y)),
    );
    // The walls at a corner are often steep to the subfield, their samples
    // in neighbouring columns far apart in depth: as far as a march allows.
    let tolerance = STEEP_DEPTH_CELLS * grid.h;
    for (di, dj) in (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))) {
        let Some(range) = sub.ray(i + di, j + dj) else {
            continue;
        };
        for t in sub.window(range, f.z - tolerance, f.z + tolerance) {
            let prim = sub.prim(t) & !SAME;
            if best.is_some_and(|b| b.prim == prim)
                || prim == leaving
                || (sub.depth(t) - f.z).abs() > tolerance
            {
                continue;
            }
            let t_max = best.map_or(f32::INFINITY, |b| b.t);
            let met_here = meet_surface(geo, prim, o, d, t_min, t_max);
            // Only the front of a surface (the back of a one-sided wall
            // beyond the corner would be black).
            if let Some((prim, th)) = met_here
                .filter(|&(p, th)| p != leaving && front_normal(geo, p, o + d * th).dot(d) < 0.0)
            {
                met.add(prim);
                best = Some(SurfaceHit {
                    t: th,
                    point: o + d * th,
                    prim,
                });
            }
        }
    }
    best
}

/// How many mesh samples of its own column a march remembers when it reads
/// a rim's neighbours.
const OWN_MESHES: usize = 8;

/// The most depth between samples of one mesh surface in neighbouring
/// columns, for triangle `prim`'s slope to `dir` (up to [`STEEP_TAN`]).
#[inline]
fn mesh_layer_gap(geo: &FieldGeometry, dir: &crate::directions::Direction, prim: u32) -> f32 {
    let cos = geo.planes[prim as usize]
        .truncate()
        .dot(dir.w)
        .abs()
        .max(1.0 / (1.0 + STEEP_TAN * STEEP_TAN).sqrt());
    let tan = (1.0 - cos * cos).max(0.0).sqrt() / cos;
    3.0 * geo.grid.h * (1.0 + tan)
}

/// The columns a march reads samples from at each cell near a surface, as
/// offsets from the ray's cell: its own first, then its eight neighbours.
const NEIGHBOURHOOD: [(i32, i32); 9] = [
    (0, 0),
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
    (1, 1),
];

/// How far beyond a rectangle's edges, in cells, a refused meeting with its
/// plane still marks a corner for [`nearer_beside`].
const EDGE_CELLS: f32 = 4.0;

/// How far beyond its edges, in cells, a triangle's plane still counts as
/// the triangle in a march.
const TRIANGLE_MARGIN: f32 = 0.05;

/// The longest stretch of ray, in cells, beyond a cell over which its
/// samples are tested against the ray.
const REACH_CELLS: f32 = 12.0;

/// Beyond this many bounding radii from the centre, a ray is marched from
/// where it enters the bounding sphere ([`march`]).
const FAR_RADII: f32 = 64.0;

/// The most tangent of the angle between a surface's normal and a
/// subfield's direction for which a march accepts the surface's samples by
/// their slope (the ray then meets the surface at about 14 degrees; 8 made
/// no difference on the demo and meshes_lens; 2 left grazing corners dark
/// until [`nearer_beside`] met corners from the neighbouring columns).
const STEEP_TAN: f32 = 4.0;
/// Depth, in cells, within which a sample of the steepest accepted surface
/// may lie off the ray and still mark its crossing in the ray's cell.
const STEEP_DEPTH_CELLS: f32 = 1.5 * (1.0 + 2.0 * STEEP_TAN);

/// Whether the sample at depth `z` on the line of `cell`, of primitive
/// `prim`, may mark a crossing of the ray whose depths in that cell span
/// `span`: a surface steep to the subfield's direction is sampled in depth
/// steps of many cells' width, so its sample on the cell's line can lie well
/// off the ray's depths; it is accepted within the tolerance of its slope
/// there (as the exact hit's own depth test), up to [`STEEP_TAN`].
#[inline(never)]
fn steep_sample(
    geo: &FieldGeometry,
    dir: &crate::directions::Direction,
    cell: (i32, i32),
    z: f32,
    prim: u32,
    span: (f32, f32),
) -> bool {
    let h = geo.grid.h;
    let (lo, hi) = if span.0 <= span.1 {
        span
    } else {
        (span.1, span.0)
    };
    let dz = (lo - z).max(z - hi).max(0.0);
    if dz > STEEP_DEPTH_CELLS * h {
        return false;
    }
    let n = geo.planes[prim as usize].truncate();
    let n = if n != Vec3::ZERO {
        n
    } else {
        let p = geo.grid.point(dir, cell.0, cell.1, z);
        // Sample and crossing both lie on a sphere: no further apart than
        // its diameter.
        let sphere = geo.spheres[prim as usize];
        if sphere != glam::Vec4::ZERO && dz > 2.0 * (sphere.w.abs() + h) {
            return false;
        }
        front_normal(geo, prim, p)
    };
    let cos = n
        .dot(dir.w)
        .abs()
        .max(1.0 / (1.0 + STEEP_TAN * STEEP_TAN).sqrt());
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    dz * cos <= 1.5 * h * (cos + 2.0 * sin)
}

/// The front normal of primitive `prim` at `p` on it: a plane's, or a
/// sphere's dividing by its (signed) radius instead of normalising.
#[inline]
fn front_normal(geo: &FieldGeometry, prim: u32, p: Vec3) -> Vec3 {
    let plane = geo.planes[prim as usize];
    if plane != glam::Vec4::ZERO {
        return plane.truncate();
    }
    let sphere = geo.spheres[prim as usize];
    if sphere != glam::Vec4::ZERO {
        (p - sphere.truncate()) / sphere.w
    } else {
        geo.primitives[prim as usize].geometric_normal(p)
    }
}

/// The most triangles a walk over a mesh visits (with triangles a tenth of
/// a cell across, a walk spans about three cells).
const WALK_STEPS: usize = 32;

/// The triangle of `start`'s mesh that ray `(o, d)` crosses near `start`,
/// and where: from `start`, step across the edge beyond which the ray meets
/// the current triangle's plane (the one it lies furthest beyond, by
/// barycentric weight) until the ray meets a triangle inside its edges, or
/// within [`TRIANGLE_MARGIN`] cells of them where the walk can go no
/// further. `None` where it ends elsewhere (the mesh's boundary, or a step
/// straight back: the ray passes between two triangles' planes, beside a
/// fold or silhouette), where the ray runs parallel to a plane, or after
/// [`WALK_STEPS`] triangles. The ray's parameter is not bounded: callers
/// check it.
fn walk_to_crossing(geo: &FieldGeometry, start: u32, o: Vec3, d: Vec3) -> Option<(u32, f32)> {
    let (mut current, mut previous) = (start, crate::primitive::NO_NEIGHBOUR);
    for _ in 0..WALK_STEPS {
        let triangle = &geo.mesh[current as usize];
        let [a, b, c] = triangle.corners;
        // The plane through the corners, its normal unnormalised.
        let nn = (b - a).cross(c - a);
        let along = nn.dot(d);
        if along * along <= 1e-12 * nn.length_squared() {
            return None;
        }
        let t = nn.dot(a - o) / along;
        let p = o + d * t;
        // Barycentric weights of the edges' opposite corners, unnormalised
        // (by twice the area squared): negative beyond the edge.
        let inside = [
            (b - a).cross(p - a).dot(nn),
            (c - b).cross(p - b).dot(nn),
            (a - c).cross(p - c).dot(nn),
        ];
        let (edge, least) = (0..3)
            .map(|e| (e, inside[e]))
            .fold((0, f32::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
        if least >= 0.0 {
            return Some((current, t));
        }
        let next = triangle.neighbours[edge];
        if next == crate::primitive::NO_NEIGHBOUR || next == previous {
            // Nowhere further: the ray passes beside the mesh's boundary or
            // between two triangles' planes (beside a fold, a silhouette),
            // or within `TRIANGLE_MARGIN` cells of this triangle.
            let margin = TRIANGLE_MARGIN * geo.grid.h;
            return crate::primitive::triangle_holds(a, b, c, p, margin).then_some((current, t));
        }
        (previous, current) = (current, next);
    }
    None
}

/// Where along ray `(o, d)` it meets the plane of planar primitive `prim`
/// (`None` for a sphere, or a ray parallel to the plane).
#[inline]
fn plane_distance(geo: &FieldGeometry, prim: u32, o: Vec3, d: Vec3) -> Option<f32> {
    let plane = geo.planes[prim as usize];
    let along = plane.truncate().dot(d);
    (along != 0.0).then(|| (plane.w - plane.truncate().dot(o)) / along)
}

/// Where ray `(o, d)` meets the surface of primitive `prim` first in
/// `(t_min, t_max)`, and which primitive it meets there: `prim` itself, or
/// for a triangle of a mesh the one a walk from it reaches.
#[inline]
fn meet_surface(
    geo: &FieldGeometry,
    prim: u32,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<(u32, f32)> {
    if let Some(t) = meet(geo, prim, o, d, t_min, t_max) {
        return Some((prim, t));
    }
    if geo.mesh[prim as usize].alone() {
        return None;
    }
    // Where the triangle's own plane is met more than a cell beyond
    // `t_max`, the surface near it is too.
    if plane_distance(geo, prim, o, d).is_some_and(|t| t > t_max + geo.grid.h) {
        return None;
    }
    walk_to_crossing(geo, prim, o, d).filter(|&(_, t)| t > t_min && t < t_max)
}

/// Where ray `(o, d)` meets primitive `prim` first in `(t_min, t_max)`
/// (a sphere read from [`FieldGeometry::spheres`]).
#[inline]
fn meet(geo: &FieldGeometry, prim: u32, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
    let sphere = geo.spheres[prim as usize];
    if sphere != glam::Vec4::ZERO {
        crate::primitive::sphere_intersect(sphere.truncate(), sphere.w.abs(), o, d, t_min, t_max)
    } else {
        geo.primitives[prim as usize].intersect(o, d, t_min, t_max)
    }
}

/// Irradiance at `p` on primitive `prim`, interpolated bilinearly over the
/// elements of the subfield nearest the normal (read from the surface's
/// irradiance map where it has one).
pub fn interpolated_irradiance(field: &LightField, p: Vec3, prim: u32) -> Vec3 {
    irradiance_from(field, p, prim, || field.geometry.element_direction(prim, p))
}

/// [`interpolated_irradiance`] without the irradiance maps: searching the
/// rays of the field around `p` for the surface's elements.
pub fn searched_irradiance(field: &LightField, p: Vec3, prim: u32) -> Vec3 {
    let k = field.geometry.element_direction(prim, p);
    irradiance_in(field, p, prim, k)
}

/// [`irradiance_in`] through subfield `k()`, from the surface's irradiance
/// map where it has one (then `k` is not asked).
#[inline]
fn irradiance_from(field: &LightField, p: Vec3, prim: u32, k: impl FnOnce() -> usize) -> Vec3 {
    match field.irradiance_maps().irradiance(prim, p) {
        Some(e) => e,
        None => irradiance_in(field, p, prim, k()),
    }
}

/// Irradiance at `p` on `prim`, interpolated bilinearly over the
/// T-intersections of subfield `k` around `p` (each reads its element).
fn irradiance_in(field: &LightField, p: Vec3, prim: u32, k: usize) -> Vec3 {
    let geo = &field.geometry;
    let grid = &geo.grid;
    let dir = geo.directions.get(k);
    let sub = &geo.subfields[k];
    let n = geo.normal_at(prim, p);
    let cos = n.dot(dir.w).abs().max(0.05);
    let tol = grid.h * (1.0 + (1.0 - cos * cos).sqrt() / cos) * 1.5;
    // The bilinear footprint of `p` (as `FieldGeometry::bilinear_cells`) and
    // its depth, found once for the four look-ups.
    let f = grid.to_frame(dir, p);
    let cells = bilinear_footprint(Vec2::new(
        grid.cell_coord(f.x) - 0.5,
        grid.cell_coord(f.y) - 0.5,
    ));
    let mut sum = Vec3::ZERO;
    let mut weight = 0.0;
    for (i, j, w) in cells {
        if w <= 0.0 {
            continue;
        }
        if let Some(t) = sub
            .ray(i, j)
            .and_then(|r| geo.tint_at_depth(sub, r, f.z, prim, tol))
        {
            let e = sub.element(t);
            if e != NO_ELEMENT {
                sum += field.radiance.irradiance[e as usize] * w;
                weight += w;
            }
        }
    }
    if weight > 0.0 {
        return sum / weight;
    }
    // Fall back to the element linked to the nearest T-intersection.
    let (i, j) = geo.nearest_cell(k, p);
    geo.tint_near(k, i, j, p, prim, 4.0 * tol)
        .map(|t| sub.element(t))
        .filter(|&e| e != NO_ELEMENT)
        .map(|e| field.radiance.irradiance[e as usize])
        .unwrap_or(Vec3::ZERO)
}

/// The stored radiance leaving `p` on `prim` along `out` (unit), blended over
/// the neighbouring directions and, in each, the rays around `p`.
pub fn stored_radiance(field: &LightField, p: Vec3, prim: u32, out: Vec3) -> Vec3 {
    let geo = &field.geometry;
    let n = geo.normal_at(prim, p);
    let cos = out.dot(n).abs().max(0.05);
    let tol = geo.grid.h * (1.0 + (1.0 - cos * cos).sqrt() / cos) * 1.5;
    let mut sum = Vec3::ZERO;
    let mut weight = 0.0;
    for (o, wd) in geo.directions.neighbours(out) {
        if wd <= 0.0 {
            continue;
        }
        let k = o.index as usize;
        let want_same = !o.flipped;
        for (i, j, wr) in geo.bilinear_cells(k, p) {
            if wr <= 0.0 {
                continue;
            }
            if let Some(t) = geo.tint_near(k, i, j, p, prim, tol) {
                if (geo.subfields[k].prim(t) & SAME != 0) == want_same {
                    sum += field.radiance_out(k, t) * (wd * wr);
                    weight += wd * wr;
                }
            }
        }
    }
    if weight > 0.0 {
        sum / weight
    } else {
        Vec3::ZERO
    }
}

/// Radiance arriving at `o` from direction `-d`: the surface the ray sees,
/// its emission and diffuse light from the elements, and specular light
/// followed through the field for `specular_depth` bounces.
pub fn interpolated_radiance(
    field: &LightField,
    o: Vec3,
    d: Vec3,
    depth: u32,
    settings: &RenderSettings,
    seed: u32,
) -> Vec3 {
    radiance_along(field, o, d, NO_PRIM, depth, settings, seed).0
}

/// [`interpolated_radiance`] of a ray leaving primitive `leaving`.
fn radiance_along(
    field: &LightField,
    o: Vec3,
    d: Vec3,
    leaving: u32,
    depth: u32,
    settings: &RenderSettings,
    seed: u32,
) -> (Vec3, Vec3) {
    let geo = &field.geometry;
    match march_in(geo, o, d, surface_epsilon(geo), leaving) {
        (Some(hit), k_ray) => (
            shade(field, d, &hit, k_ray, depth, settings, seed, Bounce::March),
            geo.material_of(hit.prim).emission,
        ),
        (None, _) => (Vec3::ZERO, Vec3::ZERO),
    }
}

/// The density in solid angle with which [`glossy_direction`] samples
/// direction `wi` of the lobe (Beckmann roughness `alpha`) around the mirror
/// direction of `view` about `n`: `D(h) cos(h) / (4 |view . h|)`.
fn glossy_density(n: Vec3, view: Vec3, alpha: f32, wi: Vec3) -> f32 {
    let half = (view + wi).normalize_or_zero();
    let cos_h = half.dot(n);
    if cos_h <= 0.0 || wi.dot(n) <= 0.0 {
        return 0.0;
    }
    let cos2 = cos_h * cos_h;
    let tan2 = (1.0 - cos2) / cos2;
    let d = (-tan2 / (alpha * alpha)).exp() / (std::f32::consts::PI * alpha * alpha * cos2 * cos2);
    d * cos_h / (4.0 * view.dot(half).abs().max(1e-6))
}

/// The emitters' light a glossy lobe reflects at `origin` (shading normal
/// `n`, towards `view`), per unit `ks`: `count` samples of each emitter,
/// weighted by the lobe's density over the emitter's, so that with the
/// lobe's own samples (which leave emission out) the estimate is that of
/// the lobe alone. An emitter sample counts where a march towards it meets
/// it, or nothing before it.
fn glossy_emitters(
    geo: &FieldGeometry,
    origin: Vec3,
    n: Vec3,
    view: Vec3,
    alpha: f32,
    count: u32,
    seed: u32,
) -> Vec3 {
    let t_min = surface_epsilon(geo);
    let mut total = Vec3::ZERO;
    for &e in &geo.emitters {
        let prim = &geo.primitives[e as usize];
        let le = geo.material_of(e).emission;
        let mut sum = 0.0;
        for s in 0..count {
            let (u, v) = sample_2d(s, count, hash(seed ^ e.wrapping_mul(0x9e37_79b9)));
            let Some((wi, dist, weight)) = sample_emitter(prim, origin, u, v) else {
                continue;
            };
            let density = glossy_density(n, view, alpha, wi);
            if density <= 0.0 {
                continue;
            }
            let seen = march(geo, origin, wi, t_min);
            let visible = seen.is_none_or(|h| {
                geo.primitives[h.prim as usize].object == prim.object || h.t >= dist * (1.0 - 1e-3)
            });
            if visible {
                sum += density * weight;
            }
        }
        total += le * (sum / count as f32);
    }
    total
}

/// The radiance leaving `hit` back along ray direction `d`: its emission,
/// diffuse light from the elements (read through subfield `k_ray`, or the
/// one nearest `d` where that is [`UNKNOWN_SUBFIELD`], for a
/// curved primitive) and specular light followed for the remaining bounces.
#[allow(clippy::too_many_arguments)]
fn shade(
    field: &LightField,
    d: Vec3,
    hit: &SurfaceHit,
    k_ray: usize,
    depth: u32,
    settings: &RenderSettings,
    seed: u32,
    bounce: Bounce,
) -> Vec3 {
    let geo = &field.geometry;
    let prim = &geo.primitives[hit.prim as usize];
    let ng = front_normal(geo, hit.prim, hit.point);
    if ng.dot(d) >= 0.0 {
        return Vec3::ZERO; // the back of a one-sided surface
    }
    // As in Mitsuba, a surface emits and reflects only towards the side its
    // shading normal faces: where a smooth mesh's interpolated normal leans
    // away from the eye (a box of shared vertices seen near its edges), it
    // is black.
    let n = prim.shading_normal(hit.point);
    if n.dot(d) >= 0.0 {
        return Vec3::ZERO;
    }
    // Textured channels are read at the hit itself, as sharp as Mitsuba's.
    let material = geo.material_at(hit.prim, hit.point);
    let mut l = material.emission;
    if material.kd != Vec3::ZERO {
        // Diffuse light from the elements around the hit: a planar
        // primitive's lie in its one element subfield; a curved one's are
        // spread over all directions, so they are read through the subfield
        // the march has just walked (its cells around the hit are in cache).
        let irradiance = irradiance_from(field, hit.point, hit.prim, || {
            match geo.element_directions[hit.prim as usize] {
                u32::MAX if k_ray == UNKNOWN_SUBFIELD => geo.directions.nearest(d).index as usize,
                u32::MAX => k_ray,
                k => k as usize,
            }
        });
        l += material.kd * std::f32::consts::FRAC_1_PI * irradiance;
    }
    if material.is_specular() {
        let view = -d;
        if depth >= settings.specular_depth {
            // Use what propagation stored for this surface's specular part:
            // its total leaving radiance less the emitted and diffuse `l`.
            let total = stored_radiance(field, hit.point, hit.prim, view);
            return (total - l).max(Vec3::ZERO) + l;
        }
        let origin = bounce_origin(geo, hit, ng);
        // A bounce off a convex surface cannot meet it again (near its
        // silhouette the field's tolerances would otherwise let it).
        let leaving = left_behind(geo, hit);
        if material.is_glossy() {
            let count = if depth == 0 {
                settings.glossy_samples.max(1)
            } else {
                1
            };
            // At the first bounce the emitters are sampled directly (a
            // small light's highlight would sparkle through the lobe's few
            // samples) and the lobe's samples carry only the light that is
            // not emitted where they land.
            let lit = depth == 0 && !geo.emitters.is_empty();
            let mut sum = Vec3::ZERO;
            for s in 0..count {
                if let Some(r) = glossy_direction(n, view, material.glossiness, s, count, seed) {
                    let (found, emitted) = radiance_along(
                        field,
                        origin,
                        r,
                        leaving,
                        depth + 1,
                        settings,
                        hash(seed ^ s),
                    );
                    sum += if lit {
                        (found - emitted).max(Vec3::ZERO)
                    } else {
                        found
                    };
                }
            }
            l += material.ks * sum / count as f32;
            if lit {
                l += material.ks
                    * glossy_emitters(geo, origin, n, view, material.glossiness, count, seed);
            }
        } else {
            let r = 2.0 * view.dot(n) * n - view;
            let t_min = surface_epsilon(geo);
            let (hit, k) = match bounce {
                Bounce::March => march_in(geo, origin, r, t_min, leaving),
                Bounce::Record(record) => {
                    let (hit, k, met) = march_met(geo, origin, r, t_min, leaving);
                    *record = met;
                    (hit, k)
                }
                Bounce::Among(met) => match nearest_among(geo, met, origin, r, t_min, leaving) {
                    Some(hit) => (hit, UNKNOWN_SUBFIELD),
                    None => march_in(geo, origin, r, t_min, leaving),
                },
            };
            if let Some(hit) = hit {
                let next = shade(field, r, &hit, k, depth + 1, settings, seed, Bounce::March);
                l += material.ks * next;
            }
        }
    }
    l
}

/// Where a bounce off `hit` (geometric normal `ng`) leaves from: lifted off
/// the surface, and on a rectangle kept two epsilons inside its edges, so
/// that a bounce from the line where two walls meet meets the other wall
/// beyond `t_min` instead of slipping past it out of the scene.
fn bounce_origin(geo: &FieldGeometry, hit: &SurfaceHit, ng: Vec3) -> Vec3 {
    let eps = surface_epsilon(geo);
    let mut p = hit.point;
    if let crate::primitive::PrimKind::Quad {
        origin,
        edge_u,
        edge_v,
    } = geo.primitives[hit.prim as usize].kind
    {
        for edge in [edge_u, edge_v] {
            let (len2, inset) = (edge.length_squared(), 2.0 * eps * edge.length());
            if len2 > 2.0 * inset {
                let a = (p - origin).dot(edge);
                p += edge * ((a.clamp(inset, len2 - inset) - a) / len2);
            }
        }
    }
    p + ng * eps
}

/// The paper's eye: rasterise the lens into every subfield, refract each ray
/// that strikes it through the thin lens onto the image plane.
fn render_paper_lens(field: &LightField, view: &View, settings: &RenderSettings) -> Image {
    let geo = &field.geometry;
    let grid = &geo.grid;
    let (w, h) = (view.width as usize, view.height as usize);
    let right = view.right();
    let (tan_x, tan_y) = view.tan_half_fov();
    // A pinhole view gets a lens that subtends about one direction cell from
    // the plane in focus, so that every focused point sends rays of several
    // subfields through it.
    let half = if view.aperture_radius > 0.0 {
        view.aperture_radius
    } else {
        (view.focus_distance * settings.paper_lens_cells * 2.0 / (geo.params.m as f32 - 1.0))
            .max(2.0 * grid.h)
    };
    // Image plane at distance v behind the lens; the lens focuses the plane at
    // `focus_distance`: 1/f = 1/u + 1/v.
    let v = 1.0f32;
    let u = view.focus_distance;
    let focal = 1.0 / (1.0 / u + 1.0 / v);
    let centre = view.origin;
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(a, b)| centre + (right * a + view.up * b) * half);
    // Fixed chunks of subfields, each with its own partial image, summed in
    // order: the same bytes for any number of threads.
    const CHUNKS: usize = 16;
    let k_count = geo.subfields.len();
    let chunk_len = k_count.div_ceil(CHUNKS);
    let partial: Vec<(Vec<Vec3>, Vec<f32>)> = (0..CHUNKS)
        .into_par_iter()
        .map(|c| {
            let mut sum = vec![Vec3::ZERO; w * h];
            let mut wsum = vec![0.0f32; w * h];
            for k in (c * chunk_len)..((c + 1) * chunk_len).min(k_count) {
                let dir = geo.directions.get(k);
                let sub = &geo.subfields[k];
                for flipped in [false, true] {
                    let travel = if flipped { -dir.w } else { dir.w };
                    let cos = -travel.dot(view.forward);
                    if cos <= 1e-3 {
                        continue; // not travelling into the lens from the front
                    }
                    // Focal point of this bundle of parallel rays.
                    let focus_point = centre + travel * (focal / cos);
                    let proj = corners.map(|c| grid.to_frame(dir, c));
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
                            if (sub.prim(t) & SAME != 0) == flipped {
                                continue; // a back face faces the lens
                            }
                            let radiance = field.radiance_out(k, t);
                            // Refract through the focal point onto the image plane.
                            let image_point = q + (focus_point - q) * (v / focal);
                            let rel = image_point - centre;
                            let x = -rel.dot(right) / (v * tan_x);
                            let y = rel.dot(view.up) / (v * tan_y);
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
            (sum, wsum)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::{build_field, BuildHooks};
    use crate::field::FieldParams;
    use crate::propagate::PropagationParams;

    #[test]
    fn a_bounce_from_where_two_walls_meet_meets_the_other_wall() {
        let field = build_field(
            &crate::mitsuba::demo_scene(),
            "test",
            FieldParams { n: 80, m: 6 },
            &PropagationParams::default(),
            &mut BuildHooks {
                phase: &mut |_, _| {},
                tick: &|_| {},
                cycle: &mut |_| {},
            },
        );
        let geo = &field.geometry;
        // The demo's glossy wall (facing -x) and the floor (facing +y).
        let facing = |n: Vec3| {
            (0..geo.primitives.len() as u32)
                .find(|&p| geo.planes[p as usize].truncate().dot(n) > 0.999)
                .expect("wall")
        };
        let wall = facing(Vec3::NEG_X);
        assert!(geo.materials[geo.primitives[wall as usize].object as usize].is_specular());
        // Planes are `n . x = w`.
        let floor_y = geo.planes[facing(Vec3::Y) as usize].w;
        let wall_x = -geo.planes[wall as usize].w;
        let eye = field.views[0].origin;
        let settings = RenderSettings::default();
        let seen = |p: Vec3| {
            let d = (p - eye).normalize();
            let hit = SurfaceHit {
                t: (p - eye).length(),
                point: p,
                prim: wall,
            };
            let k = geo.directions.nearest(d).index as usize;
            shade(&field, d, &hit, k, 0, &settings, 0, Bounce::March)
        };
        // On the line where the wall meets the floor, and a cell above it:
        // the wall's reflection of the floor is there in both.
        let edge = seen(Vec3::new(wall_x, floor_y, 0.0));
        let above = seen(Vec3::new(wall_x, floor_y + geo.grid.h, 0.0));
        assert!(
            edge.length() > 0.7 * above.length(),
            "at the edge {edge}, a cell above {above}"
        );
    }
}
