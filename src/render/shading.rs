//! Shading a hit: the stored diffuse light, glossy lobes over the emitters
//! and the lights that are no surface, and ideal mirrors and glass followed
//! through the field.

use super::anchors::{nearest_among, Bounce};
use super::hits::{
    find, front_normal, left_behind, march_met, surface_epsilon, NO_PRIM, UNKNOWN_SUBFIELD,
};
use super::lookup::{irradiance_from, radiance_along, stored_radiance};
use super::{RenderSettings, Visibility};
use crate::field::{FieldGeometry, SurfaceHit};
use crate::fieldfile::LightField;
use crate::propagate::sample_emitter;
use crate::sampling::{glossy_direction, hash, sample_2d};
use glam::Vec3;

/// The density in solid angle with which [`glossy_direction`] samples
/// direction `wi` of the lobe (Beckmann roughness `alpha`) around the mirror
/// direction of `view` about `n`: `D(h) cos(h) / (4 |view . h|)`.
pub(super) fn glossy_density(n: Vec3, view: Vec3, alpha: f32, wi: Vec3) -> f32 {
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
#[allow(clippy::too_many_arguments)] // the lobe, its samples and how rays find surfaces
pub(super) fn glossy_emitters(
    geo: &FieldGeometry,
    visibility: Visibility,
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
            let (seen, _) = find(geo, visibility, origin, wi, t_min, NO_PRIM);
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
pub(super) fn glossy_delta_lights(
    geo: &FieldGeometry,
    visibility: Visibility,
    origin: Vec3,
    n: Vec3,
    view: Vec3,
    alpha: f32,
) -> Vec3 {
    let t_min = surface_epsilon(geo);
    let mut total = Vec3::ZERO;
    for light in &geo.lights.delta {
        let Some((wi, dist, e)) = light.towards(origin) else {
            continue;
        };
        let density = glossy_density(n, view, alpha, wi);
        if density > 0.0
            && find(geo, visibility, origin, wi, t_min, NO_PRIM)
                .0
                .is_none_or(|h| h.t >= dist)
        {
            total += e * density;
        }
    }
    total
}

/// The geometric and shading normals of `hit` when both face the ray of
/// direction `d`, or `None`: the back of a one-sided surface, or (as in
/// Mitsuba, where a surface emits and reflects only towards the side its
/// shading normal faces) a smooth mesh whose interpolated normal leans away
/// from the eye (a box of shared vertices seen near its edges): black.
fn facing_normals(geo: &FieldGeometry, hit: &SurfaceHit, d: Vec3) -> Option<(Vec3, Vec3)> {
    let ng = front_normal(geo, hit.prim, hit.point);
    if ng.dot(d) >= 0.0 {
        return None;
    }
    let n = geo.primitives[hit.prim as usize].shading_normal(hit.point);
    if n.dot(d) >= 0.0 {
        return None;
    }
    Some((ng, n))
}

/// Irradiance from the elements around `hit`: a planar primitive's lie in
/// its one element subfield; a curved one's are spread over all
/// directions, so they are read through the subfield the march has just
/// walked, `k_ray` (its cells around the hit are in cache), or the one
/// nearest `d` where that is [`UNKNOWN_SUBFIELD`].
fn irradiance_at_hit(field: &LightField, hit: &SurfaceHit, k_ray: usize, d: Vec3) -> Vec3 {
    let geo = &field.geometry;
    irradiance_from(field, hit.point, hit.prim, || {
        match geo.element_directions[hit.prim as usize] {
            u32::MAX if k_ray == UNKNOWN_SUBFIELD => geo.directions.nearest(d).index as usize,
            u32::MAX => k_ray,
            k => k as usize,
        }
    })
}

/// The radiance leaving `hit` back along ray direction `d`: its emission,
/// diffuse light from the elements (read through subfield `k_ray`, or the
/// one nearest `d` where that is [`UNKNOWN_SUBFIELD`], for a
/// curved primitive) and specular light followed for the remaining bounces.
#[allow(clippy::too_many_arguments)]
pub(super) fn shade(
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
    let Some((ng, n)) = facing_normals(geo, hit, d) else {
        return Vec3::ZERO;
    };
    // Textured channels are read at the hit itself, as sharp as Mitsuba's.
    let material = geo.material_at(hit.prim, hit.point);
    let mut l = if depth == 0 && settings.hide_emitters {
        Vec3::ZERO
    } else {
        material.emission
    };
    let mut diffuse = Vec3::ZERO;
    if material.kd != Vec3::ZERO {
        diffuse =
            material.kd * std::f32::consts::FRAC_1_PI * irradiance_at_hit(field, hit, k_ray, d);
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
pub(super) struct Bouncing {
    pub(super) origin: Vec3,
    pub(super) n: Vec3,
    pub(super) view: Vec3,
    pub(super) leaving: u32,
    pub(super) depth: u32,
    pub(super) seed: u32,
}

/// Adds to `l` the light a glossy lobe of roughness `alpha` and reflectance
/// `ks` gathers towards the viewer: its samples' (`glossy_samples` at the
/// first bounce, one after), and the emitters' and delta lights' highlights
/// found directly.
pub(super) fn add_glossy_light(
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
        *l += ks
            * glossy_emitters(
                geo,
                settings.visibility,
                origin,
                n,
                view,
                alpha,
                count,
                seed,
            );
    }
    // A light at a point or at infinity in one direction is met by no lobe
    // sample: its highlight is found directly, at every bounce.
    *l += ks * glossy_delta_lights(geo, settings.visibility, origin, n, view, alpha);
}

/// The light an ideal mirror reflects towards the viewer (before `ks`):
/// the mirrored ray marched (or met among the primitives `bounce` holds)
/// and shaded, or the environment where it leaves the scene.
pub(super) fn mirrored_light(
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
        Bounce::March => find(geo, settings.visibility, origin, r, t_min, leaving),
        Bounce::Record(record) => {
            let (hit, k, met) = march_met(geo, origin, r, t_min, leaving);
            *record = met;
            (hit, k)
        }
        Bounce::Among(met) => match nearest_among(geo, met, origin, r, t_min, leaving) {
            Some(hit) => (hit, UNKNOWN_SUBFIELD),
            None => find(geo, settings.visibility, origin, r, t_min, leaving),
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
pub(super) const GLASS_EXTRA_DEPTH: u32 = 2;

/// The light that glass at `hit` passes towards `view` from its far side
/// (shading normal `n`, geometric `ng`, both on the view's side): the ray
/// refracted by Snell's law (straight on through a thin pane) followed
/// through the field, times the transmittance, `1 - F` and the change of
/// index (see [`crate::scene::coat::Glass::transmitted`]); nothing under total
/// internal reflection.
#[allow(clippy::too_many_arguments)] // the shading's state, as `shade`'s
pub(super) fn refracted(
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
pub(super) fn bounce_origin(geo: &FieldGeometry, hit: &SurfaceHit, ng: Vec3) -> Vec3 {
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
