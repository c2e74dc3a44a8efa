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

pub mod coverage;

use crate::field::{bilinear_footprint, FieldGeometry, SurfaceHit, NO_ELEMENT};
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::propagate::sample_emitter;
use crate::sampling::{concentric_disk, glossy_direction, hash, sample_2d};
use crate::scene::View;
use crate::tolerance::HIT_TIE;
use glam::{Vec2, Vec3};
use march::march_counting;
use rayon::prelude::*;
use walk::walk_to_crossing;

mod cells;
mod march;
mod walk;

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
    /// Show the emitters and the environment seen straight from the eye
    /// black, as Mitsuba's `hide_emitters` does (they still light the
    /// scene and show in reflections); a field built from a scene that
    /// asks for it ([`crate::fieldfile::BuildInfo::hide_emitters`]) is
    /// rendered so whatever this says.
    pub hide_emitters: bool,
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
            hide_emitters: false,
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
        smooth_edges(field, view, settings, &seen, None, &mut img, tally);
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
    let frame = Frame {
        field,
        settings,
        camera: view.rays(),
        t_min: surface_epsilon(&field.geometry),
        w: view.width,
        h: view.height,
        tally,
    };
    let (w, h) = (view.width, view.height);
    let anchors: Vec<Vec<Anchor>> = (0..h.div_ceil(2))
        .into_par_iter()
        .map(|b| frame.anchor_row(b))
        .collect();
    let rows: Vec<PixelRow> = (0..h)
        .into_par_iter()
        .map(|y| frame.pixel_row(y, &anchors))
        .collect();
    let mut img = Image::new(w, h);
    let mut seen = Vec::with_capacity((w * h) as usize);
    for (row, pixels) in rows.iter().zip(img.pixels.chunks_mut(w as usize)) {
        pixels.copy_from_slice(&row.radiance);
        seen.extend_from_slice(&row.seen);
    }
    smooth_edges(
        field,
        view,
        settings,
        &seen,
        Some(&anchors),
        &mut img,
        tally,
    );
    (img, if record { seen } else { Vec::new() })
}

/// What the default frame's passes share: the field, the settings, the
/// camera's rays and the work's tally.
struct Frame<'a> {
    field: &'a LightField,
    settings: &'a RenderSettings,
    camera: crate::scene::CameraRays<'a>,
    t_min: f32,
    w: u32,
    h: u32,
    tally: &'a Tally,
}

impl Frame<'_> {
    fn geo(&self) -> &FieldGeometry {
        &self.field.geometry
    }

    /// The ray through pixel `(x, y)`'s centre.
    #[inline]
    fn ray(&self, x: u32, y: u32) -> (Vec3, Vec3) {
        self.camera.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO)
    }

    /// The radiance pixel `(x, y)` sees along `d` at `hit` (found in
    /// subfield `k`).
    #[inline]
    fn shaded(
        &self,
        x: u32,
        y: u32,
        d: Vec3,
        hit: Option<SurfaceHit>,
        k: usize,
        bounce: Bounce,
    ) -> Vec3 {
        let seed = hash(y * self.w + x);
        match hit {
            Some(hit) => shade(self.field, d, &hit, k, 0, self.settings, seed, bounce),
            None => escaped_from_eye(self.geo(), self.settings, d),
        }
    }

    /// Row `b` of anchors: pixels `(2a, 2b)`, marched.
    fn anchor_row(&self, b: u32) -> Vec<Anchor> {
        let row = (0..self.w.div_ceil(2))
            .map(|a| {
                let (x, y) = (2 * a, 2 * b);
                let (o, d) = self.ray(x, y);
                let (hit, k, met) = march_met(self.geo(), o, d, self.t_min, NO_PRIM);
                // Unknown (so pixels between march theirs) unless a
                // mirror bounce records what it met.
                let mut bounce = Met {
                    overflow: true,
                    ..Met::default()
                };
                let radiance = self.shaded(x, y, d, hit, k, Bounce::Record(&mut bounce));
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

    /// Row `y` of pixels: the anchors' as they are, every other one from
    /// what its anchors met.
    fn pixel_row(&self, y: u32, anchors: &[Vec<Anchor>]) -> PixelRow {
        let (geo, w, h) = (self.geo(), self.w, self.h);
        let anchor = |x: u32, y: u32| &anchors[(y / 2) as usize][(x / 2) as usize];
        let (mut met_pixels, mut among_tests) = (0, 0);
        let mut row = PixelRow {
            radiance: Vec::with_capacity(w as usize),
            seen: Vec::with_capacity(w as usize),
        };
        for x in 0..w {
            if x.is_multiple_of(2) && y.is_multiple_of(2) {
                row.radiance.push(anchor(x, y).radiance);
                row.seen.push(anchor(x, y).hit);
                continue;
            }
            let (o, d) = self.ray(x, y);
            let around = anchors_around(&anchor, (x, y), (w, h));
            let found = around
                .as_ref()
                .and_then(|a| Met::union(a.iter().map(|a| &a.met)))
                .and_then(|met| {
                    among_tests += met.len as u64;
                    nearest_among(geo, &met, o, d, self.t_min, NO_PRIM)
                });
            let (hit, k) = match found {
                Some(hit) => {
                    met_pixels += 1;
                    (hit, UNKNOWN_SUBFIELD)
                }
                None => march_in(geo, o, d, self.t_min, NO_PRIM),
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
            row.radiance.push(self.shaded(x, y, d, hit, k, bounce));
            row.seen.push(hit);
        }
        self.tally.flush(met_pixels, among_tests);
        row
    }
}

/// One row of the default frame's pixels.
struct PixelRow {
    radiance: Vec<Vec3>,
    seen: Vec<Option<SurfaceHit>>,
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
/// With `anchors` (the default frame), each such ray meets what the four
/// anchors around it met, as a pixel between anchors does, and is marched
/// only where that tells nothing (on the demo none are; on `knot_box`, 43%).
fn smooth_edges(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    seen: &[Option<SurfaceHit>],
    anchors: Option<&[Vec<Anchor>]>,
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
                    let (px, py) = (x as f32 + u, y as f32 + v);
                    let (o, d) = camera.ray(px, py, Vec2::ZERO);
                    // As a pixel between anchors: among what the anchors
                    // around the ray met, else marched.
                    let among = anchors
                        .and_then(|anchors| anchors_met_around(anchors, px, py))
                        .and_then(|met| nearest_among(geo, &met, o, d, t_min, NO_PRIM));
                    let (hit, k) = match among {
                        Some(hit) => (hit, UNKNOWN_SUBFIELD),
                        None => march_in(geo, o, d, t_min, NO_PRIM),
                    };
                    sum += match hit {
                        Some(hit) => shade(
                            field,
                            d,
                            &hit,
                            k,
                            0,
                            settings,
                            hash(seed ^ s),
                            Bounce::March,
                        ),
                        None => escaped_from_eye(geo, settings, d),
                    };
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
                    .is_some_and(|t| t >= b.t - HIT_TIE && t - b.t < geo.grid.h)
        }) {
            continue;
        }
        // Ties (a ray along two surfaces' edge) go to the first primitive.
        let t_max = best.map_or(f32::INFINITY, |b| b.t + HIT_TIE);
        let hit = meet_surface(geo, seed, o, d, t_min, t_max).filter(|&(p, _)| p != leaving);
        if let Some((prim, t)) =
            hit.filter(|&(p, t)| best.is_none_or(|b| t < b.t - HIT_TIE || p < b.prim))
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

/// What the four anchors around image point `(px, py)` (in pixels) met
/// together (`None` where that is too much to hold): at an image's border,
/// the nearest anchors.
fn anchors_met_around(anchors: &[Vec<Anchor>], px: f32, py: f32) -> Option<Met> {
    // Anchor (a, b) is pixel (2a, 2b), its ray through that pixel's centre.
    let bracket = |p: f32, n: usize| {
        let a = ((p - 0.5) / 2.0).floor();
        let last = n.saturating_sub(1) as f32;
        (
            a.clamp(0.0, last) as usize,
            (a + 1.0).clamp(0.0, last) as usize,
        )
    };
    let (b0, b1) = bracket(py, anchors.len());
    let (a0, a1) = bracket(px, anchors.first().map_or(0, Vec::len));
    let (row0, row1) = (anchors.get(b0)?, anchors.get(b1)?);
    Met::union([
        &row0.get(a0)?.met,
        &row0.get(a1)?.met,
        &row1.get(a0)?.met,
        &row1.get(a1)?.met,
    ])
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
        return geo.lights.escaped(d);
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
        Some(t) if sub.along_w(t) == oriented.flipped => field.radiance_out(k, t),
        Some(_) => Vec3::ZERO,
        None => geo.lights.escaped(d),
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
    crate::tolerance::surface_offset(geo.grid.radius)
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
        crate::intersect::sphere(sphere.truncate(), sphere.w.abs(), o, d, t_min, t_max)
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

/// The irradiance maps of `field`'s flat surfaces and spheres, made on
/// first use (from the field's own search, [`searched_irradiance`]).
pub fn irradiance_maps(field: &LightField) -> &crate::field::maps::IrradianceMaps {
    field.maps.get_or_init(|| {
        crate::field::maps::IrradianceMaps::new(
            &field.geometry,
            &field.radiance.irradiance,
            |id, p| searched_irradiance(field, p, id),
        )
    })
}

/// [`irradiance_in`] through subfield `k()`, from the surface's irradiance
/// map where it has one (then `k` is not asked).
#[inline]
fn irradiance_from(field: &LightField, p: Vec3, prim: u32, k: impl FnOnce() -> usize) -> Vec3 {
    match irradiance_maps(field).irradiance(prim, p) {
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
    let tol = crate::field::depth_tolerance(grid.h, cos) * 1.5;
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
    let tol = crate::field::depth_tolerance(geo.grid.h, cos) * 1.5;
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
                if geo.subfields[k].along_w(t) == want_same {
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
        (None, _) if depth == 0 => (escaped_from_eye(geo, settings, d), Vec3::ZERO),
        (None, _) => (geo.lights.escaped(d), Vec3::ZERO),
    }
}

/// What a ray from the eye that leaves the scene along `d` shows: the
/// environment, unless the emitters are hidden.
fn escaped_from_eye(geo: &FieldGeometry, settings: &RenderSettings, d: Vec3) -> Vec3 {
    if settings.hide_emitters {
        Vec3::ZERO
    } else {
        geo.lights.escaped(d)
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
                geo.primitives[h.prim as usize].object == prim.object
                    || h.t >= crate::tolerance::short_of_light(dist)
            });
            if visible {
                sum += density * weight;
            }
        }
        total += le * (sum / count as f32);
    }
    total
}

/// What a glossy lobe (Beckmann roughness `alpha`, shading normal `n`,
/// towards `view`) at `origin` reflects of the point, spot and directional
/// lights, per unit `ks`: each light's irradiance at normal incidence times
/// the lobe's density towards it, where a march towards it meets nothing
/// before it.
fn glossy_delta_lights(geo: &FieldGeometry, origin: Vec3, n: Vec3, view: Vec3, alpha: f32) -> Vec3 {
    let t_min = surface_epsilon(geo);
    let mut total = Vec3::ZERO;
    for light in &geo.lights.delta {
        let Some((wi, dist, e)) = light.towards(origin) else {
            continue;
        };
        let density = glossy_density(n, view, alpha, wi);
        if density > 0.0 && march(geo, origin, wi, t_min).is_none_or(|h| h.t >= dist) {
            total += e * density;
        }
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
    let mut l = if depth == 0 && settings.hide_emitters {
        Vec3::ZERO
    } else {
        material.emission
    };
    let mut diffuse = Vec3::ZERO;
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
        diffuse = material.kd * std::f32::consts::FRAC_1_PI * irradiance;
        // Under a dielectric coat the view-independent diffuse radiance
        // leaves through the interface: less of it at grazing angles.
        l += diffuse * material.diffuse_out(-d.dot(n));
    }
    if material.is_specular() {
        let view = -d;
        // Glass is followed two bounces further: a ray through a solid
        // crosses two interfaces, and the stored radiance holds the light
        // of the diffuse surfaces through glass but not the emitters'
        // (whose light through glass reaches those surfaces as photons).
        let limit = match material.glass() {
            Some(_) => settings.specular_depth + GLASS_EXTRA_DEPTH,
            None => settings.specular_depth,
        };
        if depth >= limit {
            // Use what propagation stored for this surface's specular part:
            // its total leaving radiance less the emitted and diffuse light
            // it holds (view-independent).
            let total = stored_radiance(field, hit.point, hit.prim, view);
            return (total - (material.emission + diffuse)).max(Vec3::ZERO) + l;
        }
        // The coat's Fresnel reflectance at the view's angle (at the
        // mirrored direction's too, which makes the same angle; for a glossy
        // lobe the view's angle stands for each sample's half vector).
        let ks = material.specular_on(view.dot(n), prim.flipped);
        let origin = bounce_origin(geo, hit, ng);
        // A bounce off a convex surface cannot meet it again (near its
        // silhouette the field's tolerances would otherwise let it).
        let leaving = left_behind(geo, hit);
        let from = Bouncing {
            origin,
            n,
            view,
            leaving,
            depth,
            seed,
        };
        if material.is_glossy() {
            add_glossy_light(field, &from, (material.glossiness, ks), settings, &mut l);
        } else {
            l += ks * mirrored_light(field, &from, settings, bounce);
        }
        if let Some(glass) = material.glass() {
            l += refracted(field, hit, glass, view, n, ng, depth, settings, seed);
        }
    }
    l
}

/// Where a specular bounce of the eye leaves from: the point (lifted off
/// the surface), the shading normal, the direction back to the viewer, the
/// primitive it cannot meet again ([`NO_PRIM`] for none), the bounce's depth
/// and its seed.
struct Bouncing {
    origin: Vec3,
    n: Vec3,
    view: Vec3,
    leaving: u32,
    depth: u32,
    seed: u32,
}

/// Adds to `l` the light a glossy lobe of roughness `alpha` and reflectance
/// `ks` gathers towards the viewer: its samples' (`glossy_samples` at the
/// first bounce, one after), and the emitters' and delta lights' highlights
/// found directly.
fn add_glossy_light(
    field: &LightField,
    from: &Bouncing,
    (alpha, ks): (f32, Vec3),
    settings: &RenderSettings,
    l: &mut Vec3,
) {
    let geo = &field.geometry;
    let (origin, n, view, depth, seed) = (from.origin, from.n, from.view, from.depth, from.seed);
    let count = if depth == 0 {
        settings.glossy_samples.max(1)
    } else {
        1
    };
    // At the first bounce the emitters are sampled directly (a small
    // light's highlight would sparkle through the lobe's few samples) and
    // the lobe's samples carry only the light that is not emitted where
    // they land.
    let lit = depth == 0 && !geo.emitters.is_empty();
    let mut sum = Vec3::ZERO;
    for s in 0..count {
        if let Some(r) = glossy_direction(n, view, alpha, s, count, seed) {
            let (found, emitted) = radiance_along(
                field,
                origin,
                r,
                from.leaving,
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
    *l += ks * sum / count as f32;
    if lit {
        *l += ks * glossy_emitters(geo, origin, n, view, alpha, count, seed);
    }
    // A light at a point or at infinity in one direction is met by no lobe
    // sample: its highlight is found directly, at every bounce.
    *l += ks * glossy_delta_lights(geo, origin, n, view, alpha);
}

/// The light an ideal mirror reflects towards the viewer (before `ks`):
/// the mirrored ray marched (or met among the primitives `bounce` holds)
/// and shaded, or the environment where it leaves the scene.
fn mirrored_light(
    field: &LightField,
    from: &Bouncing,
    settings: &RenderSettings,
    bounce: Bounce,
) -> Vec3 {
    let geo = &field.geometry;
    let (origin, n, view, leaving) = (from.origin, from.n, from.view, from.leaving);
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
    let seed = from.seed;
    match hit {
        Some(hit) => shade(
            field,
            r,
            &hit,
            k,
            from.depth + 1,
            settings,
            seed,
            Bounce::March,
        ),
        None => geo.lights.escaped(r),
    }
}

/// Bounces the eye follows through glass beyond `specular_depth`.
const GLASS_EXTRA_DEPTH: u32 = 2;

/// The light that glass at `hit` passes towards `view` from its far side
/// (shading normal `n`, geometric `ng`, both on the view's side): the ray
/// refracted by Snell's law (straight on through a thin pane) followed
/// through the field, times the transmittance, `1 - F` and the change of
/// index (see [`crate::scene::coat::Glass::transmitted`]); nothing under total
/// internal reflection.
#[allow(clippy::too_many_arguments)] // the shading's state, as `shade`'s
fn refracted(
    field: &LightField,
    hit: &SurfaceHit,
    glass: &crate::scene::coat::Glass,
    view: Vec3,
    n: Vec3,
    ng: Vec3,
    depth: u32,
    settings: &RenderSettings,
    seed: u32,
) -> Vec3 {
    let geo = &field.geometry;
    let flipped = geo.primitives[hit.prim as usize].flipped;
    let Some((through, factor)) = glass.transmitted(view, n, flipped) else {
        return Vec3::ZERO;
    };
    // From just behind the surface; the primitive left cannot be met again
    // on the far side (a plane's, or a sphere's from the other side).
    let origin = hit.point - ng * surface_epsilon(geo);
    let (found, _) = radiance_along(
        field,
        origin,
        through,
        hit.prim,
        depth + 1,
        settings,
        hash(seed ^ 0x7e1f_3a5b),
    );
    factor * found
}

/// Where a bounce off `hit` (geometric normal `ng`) leaves from: lifted off
/// the surface, and on a rectangle kept two epsilons inside its edges, so
/// that a bounce from the line where two walls meet meets the other wall
/// beyond `t_min` instead of slipping past it out of the scene.
fn bounce_origin(geo: &FieldGeometry, hit: &SurfaceHit, ng: Vec3) -> Vec3 {
    let eps = surface_epsilon(geo);
    let mut p = hit.point;
    if let crate::field::primitive::PrimKind::Quad {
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
    let lens = PaperLens::new(geo, view, settings);
    let (w, h) = (lens.w, lens.h);
    // Fixed chunks of subfields, each with its own partial image, summed in
    // order: the same bytes for any number of threads.
    const CHUNKS: usize = 16;
    let k_count = geo.subfields.len();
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
struct PaperLens<'a> {
    view: &'a View,
    right: Vec3,
    tan: (f32, f32),
    half: f32,
    v: f32,
    focal: f32,
    corners: [Vec3; 4],
    w: usize,
    h: usize,
}

impl<'a> PaperLens<'a> {
    fn new(geo: &FieldGeometry, view: &'a View, settings: &RenderSettings) -> Self {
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
    fn splat_bundle(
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
        let sub = &geo.subfields[k];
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
