//! The default frame with exact visibility ([`Visibility::Exact`]): each
//! pixel's centre ray cast through the hierarchy over the field's
//! primitives, shaded from the field, and the frame's edges smoothed.

use super::anchors::Bounce;
use super::edges::smooth_edges;
use super::frame::{AnchoredFrame, Frame};
use super::hits::{cast, NO_PRIM, UNKNOWN_SUBFIELD};
use super::order::{bounce_subfield, in_key_order, ordered, Sweep};
use super::{RenderSettings, Tally, Visibility};
use crate::field::SurfaceHit;
use crate::fieldfile::LightField;
use crate::image::Image;
use crate::scene::View;
use glam::Vec3;
use rayon::prelude::*;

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
    // Each pixel's ray direction and what it meets.
    let (dirs, seen): (Vec<Vec3>, Vec<Option<SurfaceHit>>) = (0..view.height)
        .into_par_iter()
        .flat_map_iter(|y| {
            let row: Vec<_> = (0..view.width)
                .map(|x| {
                    let (o, d) = frame.ray(x, y);
                    (d, cast(geo, o, d, frame.t_min, NO_PRIM))
                })
                .collect();
            tally.flush(0, 0);
            row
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
