//! Reading the stored light at a surface point: irradiance from the
//! elements (or a surface's irradiance map) and radiance along a ray.

use super::anchors::Bounce;
use super::hits::{cast_packet, find, surface_epsilon, NO_PRIM, UNKNOWN_SUBFIELD};
use super::shading::shade;
use super::RenderSettings;
use super::Visibility;
use crate::field::bvh::PACKET;
use crate::field::{bilinear_footprint, FieldGeometry, SurfaceHit, NO_ELEMENT};
use crate::fieldfile::LightField;
use glam::{Vec2, Vec3};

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
pub(super) fn irradiance_from(
    field: &LightField,
    p: Vec3,
    prim: u32,
    k: impl FnOnce() -> usize,
) -> Vec3 {
    let corners = || field.geometry.mesh[prim as usize].corners;
    let search = |corner| searched_irradiance(field, corner, prim);
    match irradiance_maps(field).irradiance(prim, p, corners, search) {
        Some(e) => e,
        None => irradiance_in(field, p, prim, k()),
    }
}

/// Irradiance at `p` on `prim`, interpolated bilinearly over the
/// T-intersections of subfield `k` around `p` (each reads its element).
pub(super) fn irradiance_in(field: &LightField, p: Vec3, prim: u32, k: usize) -> Vec3 {
    let geo = &field.geometry;
    let grid = &geo.grid;
    let dir = geo.directions.get(k);
    let sub = geo.subfield(k);
    let n = geo.normal_at(prim, p);
    let cos = n.dot(dir.w).abs().max(0.05);
    let tol = crate::tolerance::depth_tolerance(grid.h, cos) * 1.5;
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
            .and_then(|r| geo.tint_at_depth(&sub, r, f.z, prim, tol))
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
    let tol = crate::tolerance::depth_tolerance(geo.grid.h, cos) * 1.5;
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
                if geo.subfield(k).along_w(t) == want_same {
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

/// The sum of [`interpolated_radiance`] along each of `rays` (from the
/// eye, leaving no surface), ray `j` shaded with seed `seed_of(j)`. With
/// exact visibility their first surfaces are cast together, a packet of
/// [`PACKET`] at a time: a pixel's rays through a lens are coherent.
pub(super) fn summed_radiance(
    field: &LightField,
    settings: &RenderSettings,
    rays: &[(Vec3, Vec3)],
    seed_of: impl Fn(usize) -> u32,
) -> Vec3 {
    let geo = &field.geometry;
    if settings.visibility == Visibility::Field {
        return rays
            .iter()
            .enumerate()
            .map(|(j, &(o, d))| interpolated_radiance(field, o, d, 0, settings, seed_of(j)))
            .fold(Vec3::ZERO, |a, b| a + b);
    }
    let mut sum = Vec3::ZERO;
    for (c, chunk) in rays.chunks(PACKET).enumerate() {
        let mut hits = [None; PACKET];
        cast_packet(geo, chunk, surface_epsilon(geo), &mut hits[..chunk.len()]);
        for (j, (&(_, d), hit)) in chunk.iter().zip(hits).enumerate() {
            let seed = seed_of(c * PACKET + j);
            sum += seen_from_eye(
                field,
                settings,
                d,
                hit,
                UNKNOWN_SUBFIELD,
                seed,
                Bounce::March,
            );
        }
    }
    sum
}

/// [`interpolated_radiance`] of a ray leaving primitive `leaving`.
pub(super) fn radiance_along(
    field: &LightField,
    o: Vec3,
    d: Vec3,
    leaving: u32,
    depth: u32,
    settings: &RenderSettings,
    seed: u32,
) -> (Vec3, Vec3) {
    let geo = &field.geometry;
    match find(
        geo,
        settings.visibility,
        o,
        d,
        surface_epsilon(geo),
        leaving,
    ) {
        (Some(hit), k_ray) => (
            shade(field, d, &hit, k_ray, depth, settings, seed, Bounce::March),
            geo.material_of(hit.prim).emission,
        ),
        (None, _) if depth == 0 => (escaped_from_eye(geo, settings, d), Vec3::ZERO),
        (None, _) => (geo.lights.escaped(d), Vec3::ZERO),
    }
}

/// The radiance an eye ray along `d` sees at `hit` (found in subfield
/// `k`), shaded with `seed` and `bounce`; what leaving the scene shows
/// where it meets nothing.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(super) fn seen_from_eye(
    field: &LightField,
    settings: &RenderSettings,
    d: Vec3,
    hit: Option<SurfaceHit>,
    k: usize,
    seed: u32,
    bounce: Bounce,
) -> Vec3 {
    match hit {
        Some(hit) => shade(field, d, &hit, k, 0, settings, seed, bounce),
        None => escaped_from_eye(&field.geometry, settings, d),
    }
}

/// What a ray from the eye that leaves the scene along `d` shows: the
/// environment, unless the emitters are hidden.
pub(super) fn escaped_from_eye(geo: &FieldGeometry, settings: &RenderSettings, d: Vec3) -> Vec3 {
    if settings.hide_emitters {
        Vec3::ZERO
    } else {
        geo.lights.escaped(d)
    }
}
