//! Edge smoothing of a one-ray-per-pixel frame: the pixels on a silhouette
//! or a shading edge averaged over more rays across the pixel, their
//! radiance taken from the pixel centres around them where those see the
//! same diffuse surface.

use super::anchors::Bounce;
use super::anchors::{anchors_met_around, nearest_among, Anchor, Met};
use super::hits::{
    cast_packet, front_normal, march_in, surface_epsilon, NO_PRIM, UNKNOWN_SUBFIELD,
};
use super::lookup::escaped_from_eye;
use super::order::{bounce_subfield, in_key_order, ordered, Sweep};
use super::shading::shade;
use super::{RenderSettings, Tally, Visibility};
use crate::field::bvh::PACKET;
use crate::field::{FieldGeometry, SurfaceHit};
use crate::fieldfile::LightField;
use crate::image::{luminance, Image};
use crate::sampling::{hash, sample_2d};
use crate::scene::View;
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// How much the luminances of two neighbouring pixels that see different
/// primitives must differ, relative to the brighter, for both to be
/// averaged over several rays across the pixel ([`smooth_edges`]).
pub(super) const EDGE_CONTRAST: f32 = 0.25;

/// How much the luminances of two neighbouring pixels must differ,
/// relative to the brighter, for both to be averaged over several rays
/// even where they see one primitive (a shadow's or a shading normal's
/// terminator within a triangle).
pub(super) const SHADOW_CONTRAST: f32 = 0.5;

/// Averages each pixel on an edge (a neighbour, left, right, above or
/// below, sees another primitive or none, and their luminances differ by
/// more than [`EDGE_CONTRAST`]; or it sees the same one and they differ by
/// more than [`SHADOW_CONTRAST`]) over its centre ray and
/// `settings.edge_samples` more spread over the pixel (stratified), as a
/// path tracer's pixel filter does: one ray at the centre aliases a
/// silhouette against what lies behind into a staircase of wrong pixels.
///
/// Each ray meets the nearest of what the centre rays of the pixel and its
/// neighbours met (what the image shows there), else what the anchors
/// around it met, else it is marched. A ray on a diffuse surface that one
/// of the four pixel centres around it sees too takes their radiance,
/// interpolated bilinearly over those that see it, rather than being shaded
/// anew: a diffuse surface's radiance varies smoothly between pixel
/// centres except across a shadow's edge, which the interpolation ramps
/// over a pixel as averaging rays across it does. So the cost of an edge
/// is that of finding its rays' surfaces (among 1000 spheres, a third of
/// the pixels lie on an edge, most of them on the shadows' edges).
pub(super) fn smooth_edges(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    seen: &[Option<SurfaceHit>],
    anchors: Option<&[Vec<Anchor>]>,
    img: &mut Image,
    tally: &Tally,
) {
    if settings.edge_samples == 0 {
        return;
    }
    let w = view.width as usize;
    let centre = img.pixels.clone();
    let pass = EdgePass {
        field,
        settings,
        camera: view.rays(),
        t_min: surface_epsilon(&field.geometry),
        seen,
        anchors,
        centre: &centre,
        w,
        h: view.height as usize,
    };
    if ordered(&field.geometry) {
        // The edges first, then their rays in the order of the subfield
        // their centres' bounces read.
        let edges: Vec<usize> = (0..seen.len())
            .into_par_iter()
            .filter(|&i| pass.on_edge(i % w, i / w))
            .collect();
        let keys: Vec<u32> = edges
            .iter()
            .map(|&i| {
                let d = pass.centre_ray(i % w, i / w).1;
                let k = field.geometry.directions.nearest(d).index as usize;
                bounce_subfield(&field.geometry, d, &seen[i], k)
            })
            .collect();
        let smoothed = in_key_order(&keys, Sweep::Up, tally, |e| {
            pass.smoothed(edges[e] % w, edges[e] / w)
        });
        for (i, px) in edges.into_iter().zip(smoothed) {
            img.pixels[i] = px;
        }
        return;
    }
    img.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                if pass.on_edge(x, y) {
                    *px = pass.smoothed(x, y);
                }
            }
            tally.flush(0, 0);
        });
}

/// What [`smooth_edges`] reads for every pixel.
struct EdgePass<'a> {
    field: &'a LightField,
    settings: &'a RenderSettings,
    camera: crate::scene::CameraRays<'a>,
    t_min: f32,
    seen: &'a [Option<SurfaceHit>],
    anchors: Option<&'a [Vec<Anchor>]>,
    /// Each pixel's centre ray's radiance.
    centre: &'a [Vec3],
    w: usize,
    h: usize,
}

impl EdgePass<'_> {
    /// The ray through pixel `(x, y)`'s centre.
    fn centre_ray(&self, x: usize, y: usize) -> (Vec3, Vec3) {
        self.camera.ray(x as f32 + 0.5, y as f32 + 0.5, Vec2::ZERO)
    }

    /// Whether pixel `(x, y)` lies on an edge: a neighbour sees another
    /// primitive (or none) at another luminance, or the same one at a very
    /// different luminance (a shadow's or a shading normal's terminator).
    #[inline(always)]
    fn on_edge(&self, x: usize, y: usize) -> bool {
        let (w, h) = (self.w, self.h);
        let i = y * w + x;
        let prim = |i: usize| self.seen[i].map(|hit| hit.prim);
        let here = luminance(self.centre[i]);
        let neighbours = [
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
        ];
        neighbours.into_iter().flatten().any(|j| {
            let there = luminance(self.centre[j]);
            let contrast = (here - there).abs();
            (prim(j) != prim(i) && contrast > EDGE_CONTRAST * here.max(there))
                || contrast > SHADOW_CONTRAST * here.max(there)
        })
    }

    /// The radiance of edge pixel `(x, y)`: its centre ray's and
    /// `edge_samples` more, averaged. The rays that must be cast are cast
    /// together, a packet at a time.
    fn smoothed(&self, x: usize, y: usize) -> Vec3 {
        let geo = &self.field.geometry;
        let i = y * self.w + x;
        let samples = self.settings.edge_samples;
        let seed = hash(i as u32);
        let mut sum = self.centre[i];
        let mut first = 0;
        while first < samples {
            let count = (samples - first).min(PACKET as u32) as usize;
            let mut points = [Vec2::ZERO; PACKET];
            let mut dirs = [Vec3::ZERO; PACKET];
            let mut met = [(None, UNKNOWN_SUBFIELD); PACKET];
            let (mut rays, mut cast_at) = (Vec::new(), Vec::new());
            for (j, point) in points[..count].iter_mut().enumerate() {
                let (u, v) = sample_2d(first + j as u32, samples, seed);
                *point = Vec2::new(x as f32 + u, y as f32 + v);
                let (o, d) = self.camera.ray(point.x, point.y, Vec2::ZERO);
                dirs[j] = d;
                match self.known_hit((x, y), o, d, *point) {
                    Some(found) => met[j] = found,
                    None => {
                        rays.push((o, d));
                        cast_at.push(j);
                    }
                }
            }
            let mut cast = [None; PACKET];
            cast_packet(geo, &rays, self.t_min, &mut cast[..rays.len()]);
            for (&j, hit) in cast_at.iter().zip(cast) {
                met[j].0 = hit;
            }
            for (j, (point, (hit, k))) in points.iter().zip(met).take(count).enumerate() {
                let (s, d) = (first + j as u32, dirs[j]);
                sum += match hit {
                    None => escaped_from_eye(geo, self.settings, d),
                    Some(hit) => self
                        .radiance_from_centres((point.x, point.y), &hit)
                        .unwrap_or_else(|| {
                            let seed = hash(seed ^ s);
                            shade(
                                self.field,
                                d,
                                &hit,
                                k,
                                0,
                                self.settings,
                                seed,
                                Bounce::March,
                            )
                        }),
                };
            }
            first += count as u32;
        }
        sum / (samples + 1) as f32
    }

    /// The radiance at image point `(px, py)`, whose ray meets `hit`, from
    /// the centre rays of the four pixels around it that see the same
    /// smooth surface, weighed bilinearly; `None` where none does, or where
    /// the surface's radiance may change within a pixel ([`interpolates`]).
    fn radiance_from_centres(&self, (px, py): (f32, f32), hit: &SurfaceHit) -> Option<Vec3> {
        let geo = &self.field.geometry;
        if !interpolates(geo, hit) {
            return None;
        }
        let (fx, fy) = (px - 0.5, py - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let (mut sum, mut weight) = (Vec3::ZERO, 0.0);
        for (dx, dy, wgt) in [
            (0, 0, (1.0 - tx) * (1.0 - ty)),
            (1, 0, tx * (1.0 - ty)),
            (0, 1, (1.0 - tx) * ty),
            (1, 1, tx * ty),
        ] {
            let (cx, cy) = (x0 as i64 + dx, y0 as i64 + dy);
            if cx < 0 || cy < 0 || cx >= self.w as i64 || cy >= self.h as i64 || wgt <= 0.0 {
                continue;
            }
            let j = cy as usize * self.w + cx as usize;
            if self.seen[j].is_some_and(|seen| same_surface(geo, &seen, hit)) {
                sum += wgt * self.centre[j];
                weight += wgt;
            }
        }
        (weight > 0.0).then(|| sum / weight)
    }

    /// The first surface ray `(o, d)` through image point `(px, py)` of
    /// pixel `(x, y)` meets, and the subfield it was marched in: the
    /// nearest of the surfaces the centre rays of the pixel and its eight
    /// neighbours met (what the image shows there), else as for a pixel
    /// between anchors, among what the anchors around the ray met, else
    /// marched. With [`Visibility::Exact`] it is `None`, to be cast, where
    /// the centre rays met no surface it meets, or a mesh's triangle (met
    /// by a walk over the mesh, which costs more than a cast). The centre
    /// rays are exact, so this misses only a surface that none of the nine
    /// centre rays around the ray meets and that lies in front of what they
    /// meet: something under a pixel across between their centres.
    fn known_hit(
        &self,
        (x, y): (usize, usize),
        o: Vec3,
        d: Vec3,
        point: Vec2,
    ) -> Option<(Option<SurfaceHit>, usize)> {
        let geo = &self.field.geometry;
        let around = self.seen_around(x, y);
        let exact = self.settings.visibility == Visibility::Exact;
        // A mesh's triangles are met by walking its adjacency from them,
        // which costs more than a cast.
        let mesh = |p: &u32| !geo.mesh[*p as usize].alone();
        if !(exact && around.as_slice().iter().any(mesh)) {
            if let Some(hit) = nearest_among(geo, &around, o, d, self.t_min, NO_PRIM) {
                return Some((hit, UNKNOWN_SUBFIELD));
            }
        }
        if exact {
            return None;
        }
        let among = self
            .anchors
            .and_then(|anchors| anchors_met_around(anchors, point.x, point.y))
            .and_then(|met| nearest_among(geo, &met, o, d, self.t_min, NO_PRIM));
        Some(match among {
            Some(hit) => (hit, UNKNOWN_SUBFIELD),
            None => march_in(geo, o, d, self.t_min, NO_PRIM),
        })
    }

    /// The primitives the centre rays of pixel `(x, y)` and its eight
    /// neighbours met (at most nine, so the record never overflows).
    fn seen_around(&self, x: usize, y: usize) -> Met {
        let mut met = Met::default();
        let (ys, xs) = (
            y.saturating_sub(1)..(y + 2).min(self.h),
            x.saturating_sub(1)..(x + 2).min(self.w),
        );
        for row in ys {
            for hit in self.seen[row * self.w + xs.start..row * self.w + xs.end]
                .iter()
                .flatten()
            {
                met.hit = true;
                met.add(hit.prim);
            }
        }
        met
    }
}

/// Whether the radiance at `hit` may be interpolated from the pixel centres
/// around it: where it varies slowly across a pixel, on a surface
/// reflecting only diffusely and untextured (a mirror's or a glossy lobe's
/// highlight, or a texture's edge, may change within a pixel: a textured
/// box's FLIP rose from 0.034 to 0.043 with its textures interpolated).
fn interpolates(geo: &FieldGeometry, hit: &SurfaceHit) -> bool {
    let object = geo.primitives[hit.prim as usize].object;
    !geo.materials[object as usize].is_specular() && geo.textures.object(object).is_none()
}

/// Whether hits `a` and `b` of nearby rays lie on one smooth piece of
/// surface, whose radiance one may take for the other's: one primitive, or one surface's
/// neighbouring primitives facing the same way at nearly the same depth
/// (a fine mesh's triangles; not the faces across a crease, nor a fold of
/// the surface seen in front of itself).
fn same_surface(geo: &FieldGeometry, a: &SurfaceHit, b: &SurfaceHit) -> bool {
    if a.prim == b.prim {
        return true;
    }
    let surfaces = &geo.surfaces;
    surfaces[a.prim as usize] == surfaces[b.prim as usize]
        && (a.t - b.t).abs() <= 2.0 * geo.grid.h
        && front_normal(geo, a.prim, a.point).dot(front_normal(geo, b.prim, b.point)) >= 0.95
}
