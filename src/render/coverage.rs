//! The eye's coverage: the first surface the default eye finds at each
//! pixel, checked against exact ray casting (the BVH) over the same
//! primitives.

use crate::field::bvh::Bvh;
use crate::fieldfile::LightField;
use crate::render::{first_surfaces, RenderSettings};
use crate::scene::View;
use glam::Vec2;
use rayon::prelude::*;

/// How the eye's first surfaces compare with exact ray casting, pixel by
/// pixel (pixel centres, pinhole rays).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Coverage {
    /// Pixels compared.
    pub pixels: u64,
    /// Pixels where both see nothing, or the same object at the same depth
    /// (within [`DEPTH_CELLS`] cells along the ray), or where the ray meets
    /// both objects there (an edge two surfaces share).
    pub agree: u64,
    /// Pixels where the eye sees a surface lying behind the one ray
    /// casting meets first, or nothing where ray casting meets something:
    /// the eye sees through a surface.
    pub behind: u64,
    /// Pixels where the eye sees a surface in front of the one ray casting
    /// meets, or something where ray casting meets nothing.
    pub in_front: u64,
    /// Pixels where the eye sees another object at the same depth that the
    /// ray does not meet there (a plane taken beyond its edge).
    pub other_object: u64,
    /// The first [`LISTED`] pixels `(x, y)` that see through a surface, in
    /// row order.
    pub behind_pixels: Vec<(u32, u32)>,
}

/// How many pixels that see through a surface [`Coverage`] lists.
pub const LISTED: usize = 8;

/// Depth, in cells of the field's grid, within which two hits along one
/// ray are the same place.
pub use crate::tolerance::COVERAGE_DEPTH_CELLS as DEPTH_CELLS;

impl Coverage {
    /// The share of pixels that agree.
    pub fn agreement(&self) -> f64 {
        if self.pixels == 0 {
            1.0
        } else {
            self.agree as f64 / self.pixels as f64
        }
    }

    /// Pixels that disagree.
    pub fn disagree(&self) -> u64 {
        self.pixels - self.agree
    }
}

/// Compares the first surfaces the eye finds in `view` of `field` with
/// `settings` against exact ray casting through `bvh` (built with
/// [`Bvh::from_primitives`] over the field's primitives); `None` for the
/// eyes that find no surface (nearest look-up, the paper's lens).
pub fn coverage(
    field: &LightField,
    bvh: &Bvh,
    view: &View,
    settings: &RenderSettings,
) -> Option<Coverage> {
    let seen = first_surfaces(field, view, settings)?;
    let geo = &field.geometry;
    let tolerance = DEPTH_CELLS * geo.grid.h;
    let camera = view.rays();
    let w = view.width;
    let counts = seen
        .par_iter()
        .enumerate()
        .map(|(i, eye)| {
            let (x, y) = ((i as u32 % w) as f32 + 0.5, (i as u32 / w) as f32 + 0.5);
            let (o, d) = camera.ray(x, y, Vec2::ZERO);
            let exact = bvh.intersect(o, d, f32::INFINITY);
            let mut c = Coverage {
                pixels: 1,
                ..Coverage::default()
            };
            let pixel = (i as u32 % w, i as u32 / w);
            match (eye, exact) {
                (None, None) => c.agree = 1,
                (None, Some(_)) => {
                    c.behind = 1;
                    c.behind_pixels.push(pixel);
                }
                (Some(_), None) => c.in_front = 1,
                (Some(e), Some(x)) => {
                    let object = geo.primitives[e.prim as usize].object;
                    if e.t > x.t + tolerance {
                        c.behind = 1;
                        c.behind_pixels.push(pixel);
                    } else if e.t < x.t - tolerance {
                        c.in_front = 1;
                    } else if object != x.object
                        && geo.primitives[e.prim as usize]
                            .intersect(o, d, e.t - tolerance, e.t + tolerance)
                            .is_none()
                    {
                        // (Where the ray meets both, on the line two
                        // surfaces share, either is right.)
                        c.other_object = 1;
                    } else {
                        c.agree = 1;
                    }
                }
            }
            c
        })
        .reduce(Coverage::default, |mut a, b| {
            // Rayon reduces neighbouring ranges in order: the list stays in
            // row order.
            a.behind_pixels.extend(b.behind_pixels);
            a.behind_pixels.truncate(LISTED);
            Coverage {
                pixels: a.pixels + b.pixels,
                agree: a.agree + b.agree,
                behind: a.behind + b.behind,
                in_front: a.in_front + b.in_front,
                other_object: a.other_object + b.other_object,
                behind_pixels: a.behind_pixels,
            }
        });
    Some(counts)
}
