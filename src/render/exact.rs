//! The default frame with exact visibility ([`Visibility::Exact`]): each
//! pixel's centre ray cast through the hierarchy over the field's
//! primitives, shaded from the field, and the frame's edges smoothed.

use super::anchors::Bounce;
use super::edges::smooth_edges;
use super::frame::{AnchoredFrame, Frame};
use super::hits::{cast_packet, UNKNOWN_SUBFIELD};
use super::order::{bounce_subfield, in_key_order, ordered, Sweep};
use super::{RenderSettings, Tally, Visibility};
use crate::field::SurfaceHit;
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::scene::View;
use glam::Vec3;
use rayon::prelude::*;

/// Side in pixels of the square tiles whose centre rays are cast as one
/// packet.
const TILE: u32 = 4;
const _: () = assert!((TILE * TILE) as usize <= crate::field::bvh::PACKET);

/// The frame's images before and after its edges are smoothed, and the
/// first surface each pixel's centre ray meets: every ray cast, so no
/// pixel sees through a surface the field holds nor shows one behind
/// another, however fine the mesh. Where the frame is [`ordered`] (a field
/// read from its file on first use) the pixels are shaded in the order of
/// the subfield their shading reads first.
pub(super) fn render_cast_layers(
    field: &LightField,
    view: &View,
    settings: &RenderSettings,
    tally: &Tally,
) -> (AnchoredFrame, Vec<Option<SurfaceHit>>) {
    debug_assert_eq!(settings.visibility, Visibility::Exact);
    let frame = Frame::new(field, view, settings, tally);
    let geo = frame.geo();
    let w = view.width as usize;
    // Build the hierarchy before the threads ask for it.
    geo.exact_bvh();
    // Each pixel's ray direction and what it meets, cast a tile at a time.
    let (dirs, seen): (Vec<Vec3>, Vec<Option<SurfaceHit>>) = (0..view.height.div_ceil(TILE))
        .into_par_iter()
        .flat_map_iter(|band| {
            let band = cast_band(&frame, band * TILE);
            tally.flush(0, 0);
            band
        })
        .unzip();
    let at = |i: usize| ((i % w) as u32, (i / w) as u32);
    let shaded = |i: usize| {
        let (x, y) = at(i);
        frame.shaded(x, y, dirs[i], seen[i], UNKNOWN_SUBFIELD, Bounce::March)
    };
    let radiance: Vec<Vec3> = if ordered(geo) {
        let keys: Vec<u32> = (0..seen.len())
            .map(|i| {
                let k = geo.directions.nearest(dirs[i]).index as usize;
                bounce_subfield(geo, dirs[i], &seen[i], k)
            })
            .collect();
        in_key_order(&keys, Sweep::Down, tally, shaded)
    } else {
        (0..view.height as usize)
            .into_par_iter()
            .flat_map_iter(|y| {
                let row: Vec<Vec3> = (y * w..(y + 1) * w).map(shaded).collect();
                tally.flush(0, 0);
                row
            })
            .collect()
    };
    let mut img = Image::new(view.width, view.height);
    img.pixels.copy_from_slice(&radiance);
    let centre = img.clone();
    smooth_edges(field, view, settings, &seen, None, &mut img, tally);
    (
        AnchoredFrame {
            centre,
            smoothed: img,
        },
        seen,
    )
}

/// The centre rays' directions and first surfaces of the rows from `y0`
/// to `y0 + TILE` (fewer at the image's foot), row by row, each tile of
/// [`TILE`] x [`TILE`] pixels cast as one packet.
fn cast_band(frame: &Frame, y0: u32) -> Vec<(Vec3, Option<SurfaceHit>)> {
    let (w, rows) = (frame.w, TILE.min(frame.h - y0));
    let mut band = vec![(Vec3::ZERO, None); (w * rows) as usize];
    let mut rays = Vec::with_capacity((TILE * TILE) as usize);
    let mut found = [None; (TILE * TILE) as usize];
    for x0 in (0..w).step_by(TILE as usize) {
        let cols = TILE.min(w - x0);
        rays.clear();
        for y in y0..y0 + rows {
            rays.extend((x0..x0 + cols).map(|x| frame.ray(x, y)));
        }
        let found = &mut found[..rays.len()];
        cast_packet(frame.geo(), &rays, frame.t_min, found);
        for (j, (&(_, d), hit)) in rays.iter().zip(found.iter()).enumerate() {
            let (x, y) = (x0 + j as u32 % cols, j as u32 / cols);
            band[(y * w + x) as usize] = (d, *hit);
        }
    }
    band
}
