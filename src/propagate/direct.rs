//! The emitters' first bounce by sampling: shadow rays from each element
//! to the emitters and the lights that are no surface, and the emitters'
//! images in flat mirrors.

use super::share::Share;
use super::statics::Statics;
use super::{share, PropagationParams, SceneRays};
use crate::field::primitive::PrimKind;
use crate::field::FieldGeometry;
use crate::sampling::{hash, sample_2d};
use crate::scene::Coat;
use glam::Vec3;
use rayon::prelude::*;

/// [`sampled_direct`] with the elements split between the processes of
/// `share` (each element's value is independent of the others).
pub(super) fn sampled_direct_shared(
    geo: &FieldGeometry,
    samples: u32,
    rays: &dyn SceneRays,
    share: &dyn Share,
    bounce: FirstBounce,
) -> Vec<Vec3> {
    let count = geo.elements.len();
    if !bounce.surfaces && !bounce.lights {
        return vec![Vec3::ZERO; count];
    }
    let ranks = share.ranks();
    if ranks <= 1 {
        return sampled_direct_in(geo, samples, rays, 0..count, bounce);
    }
    let mut parts: Vec<Vec<[f32; 3]>> = (0..ranks)
        .map(|r| {
            if r == share.rank() {
                sampled_direct_in(geo, samples, rays, share::range_of(count, r, ranks), bounce)
                    .into_iter()
                    .map(<[f32; 3]>::from)
                    .collect()
            } else {
                Vec::new()
            }
        })
        .collect();
    let lens: Vec<usize> = (0..ranks)
        .map(|r| share::range_of(count, r, ranks).len())
        .collect();
    let owner: Vec<usize> = (0..ranks).collect();
    share::complete(share, &mut parts, &lens, &owner);
    parts.into_iter().flatten().map(Vec3::from_array).collect()
}

/// Which lights a sampled first bounce takes.
#[derive(Debug, Clone, Copy)]
pub(super) struct FirstBounce {
    /// The emitting surfaces.
    pub(super) surfaces: bool,
    /// The lights that are no surface ([`FieldGeometry::lights`]).
    pub(super) lights: bool,
}

/// The power the irradiance `direct` (per element) brings to the
/// elements: each one's irradiance times its area as the field carries its
/// light (its étendue over its hemisphere), as the books count what the
/// receivers absorb.
pub(super) fn delivered_power(statics: &Statics, direct: &[Vec3]) -> Vec3 {
    direct
        .iter()
        .enumerate()
        .filter(|&(e, _)| statics.hemisphere[e] > 0.0)
        .map(|(e, &d)| d * (statics.element_etendue[e].0 / statics.hemisphere[e]))
        .sum()
}

/// Adds to `irradiance` (per element) what the lights that are no surface
/// bring straight to each element; the power they brought.
pub(super) fn lights_direct(
    geo: &FieldGeometry,
    params: &PropagationParams,
    rays: &dyn SceneRays,
    share: &dyn Share,
    statics: &Statics,
    irradiance: &mut [Vec3],
) -> Vec3 {
    if geo.lights.is_empty() {
        return Vec3::ZERO;
    }
    let bounce = FirstBounce {
        surfaces: false,
        lights: true,
    };
    let direct = sampled_direct_shared(geo, params.direct_samples, rays, share, bounce);
    for (e, d) in irradiance.iter_mut().zip(&direct) {
        *e += *d;
    }
    delivered_power(statics, &direct)
}

/// Irradiance at every element straight from the emitters and the lights
/// that are no surface, by sampling them (spheres by the cone they
/// subtend, planar emitters by area, the environment by the cosine and its
/// brightness) with shadow rays.
pub fn sampled_direct(geo: &FieldGeometry, samples: u32, rays: &dyn SceneRays) -> Vec<Vec3> {
    let bounce = FirstBounce {
        surfaces: true,
        lights: true,
    };
    sampled_direct_in(geo, samples, rays, 0..geo.elements.len(), bounce)
}

/// [`sampled_direct`] of the lights `bounce` names, for the elements of
/// `range` only.
pub(super) fn sampled_direct_in(
    geo: &FieldGeometry,
    samples: u32,
    rays: &dyn SceneRays,
    range: std::ops::Range<usize>,
    bounce: FirstBounce,
) -> Vec<Vec3> {
    let emitters: Vec<usize> = if bounce.surfaces {
        (0..geo.primitives.len())
            .filter(|&p| geo.material_of(p as u32).is_emitter())
            .collect()
    } else {
        Vec::new()
    };
    let elements = &geo.elements;
    let samples = samples.max(1);
    let margin = crate::tolerance::surface_offset(geo.grid.radius);
    // A shadow ray stops short of a light at a finite distance by a margin
    // larger than rounding; it passes thin glass panes.
    let passed = |origin: Vec3, dir: Vec3, dist: f32| {
        let t = if dist.is_finite() {
            crate::tolerance::short_of_light(dist) - margin
        } else {
            f32::MAX
        };
        rays.transmittance(origin, dir, t)
    };
    range
        .into_par_iter()
        .with_min_len(256)
        .map(|e| {
            if geo.material_of(elements.prim[e]).kd == Vec3::ZERO {
                return Vec3::ZERO;
            }
            let x = elements.position[e];
            let n = elements.normal[e];
            // Light must reach the front of the geometric surface too: a
            // smooth shading normal may lean towards an emitter behind it.
            let ng = geo.normal_at(elements.prim[e], x);
            let origin = x + ng * margin;
            let mut total = Vec3::ZERO;
            for &p in &emitters {
                if p as u32 == elements.prim[e] {
                    continue;
                }
                let prim = &geo.primitives[p];
                let le = geo.materials[prim.object as usize].emission;
                let seed = hash(e as u32 ^ hash(p as u32 + 1));
                let mut sum = Vec3::ZERO;
                for s in 0..samples {
                    let (u, v) = sample_2d(s, samples, seed);
                    // Sampled from the offset origin, so the shadow ray stops
                    // short of the emitter itself by a margin larger than rounding.
                    if let Some((dir, dist, weight)) = sample_emitter(prim, origin, u, v) {
                        let cos = n.dot(dir);
                        if cos > 0.0 && ng.dot(dir) > 0.0 {
                            sum += passed(origin, dir, dist) * (cos * weight);
                        }
                    }
                }
                total += le * (sum / samples as f32);
            }
            if bounce.lights {
                let seed = hash(e as u32 ^ 0x6c8e_9cf5);
                total += geo
                    .lights
                    .irradiance_at(origin, (n, ng), samples, seed, passed);
            }
            total
        })
        .collect()
}

/// Samples per emitter image in a flat mirror: a quarter of the direct
/// samples (the image is seen through the mirror, mostly through a facet
/// much smaller than the emitter's own solid angle), at least 4.
pub(super) fn mirror_samples(params: &PropagationParams) -> u32 {
    params.direct_samples.div_ceil(4).max(4)
}

/// Whether primitive `p` is an ideal mirror whose reflection is one plane's:
/// a rectangle or a triangle shaded with its own normal.
pub(super) fn is_flat_mirror(geo: &FieldGeometry, p: usize) -> bool {
    let material = geo.material_of(p as u32);
    if !material.is_specular()
        || material.is_glossy()
        || material.is_emitter()
        || material.glass().is_some()
    {
        return false;
    }
    let plane = geo.planes[p];
    if plane == glam::Vec4::ZERO {
        return false;
    }
    match geo.primitives[p].kind {
        PrimKind::Quad { .. } => true,
        PrimKind::Triangle { normals, .. } => normals
            .iter()
            .all(|m| m.dot(plane.truncate()) > 1.0 - crate::tolerance::FLAT_NORMALS_COS),
        PrimKind::Sphere { .. } => false,
    }
}

/// At most this many element and flat mirror pairs are tested for an
/// emitter image by [`sampled_mirrored`] (each test a few dozen operations,
/// a fraction of a second on two cores): a mesh of many flat mirror facets
/// would otherwise cost elements times facets.
pub(super) const MIRROR_PAIRS: usize = 50_000_000;

/// The flat mirrors whose emitter images [`sampled_mirrored`] samples (by
/// primitive): all of them, or where elements times mirrors would pass
/// [`MIRROR_PAIRS`], the largest that fit (the rest keep the field's light,
/// as curved mirrors do).
pub(super) fn sampled_flat_mirrors(geo: &FieldGeometry, pairs: usize) -> Vec<bool> {
    let mut flat = vec![false; geo.primitives.len()];
    let mut by_area: Vec<(f32, usize)> = (0..geo.primitives.len())
        .filter(|&p| is_flat_mirror(geo, p))
        .map(|p| (-geo.primitives[p].area(), p))
        .collect();
    by_area.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let room = pairs / geo.elements.len().max(1);
    for &(_, p) in by_area.iter().take(room) {
        flat[p] = true;
    }
    flat
}

/// `p` mirrored in the plane `n . x = w` (unit `n`).
pub(super) fn reflect_point(p: Vec3, plane: glam::Vec4) -> Vec3 {
    p - 2.0 * (plane.truncate().dot(p) - plane.w) * plane.truncate()
}

/// The image of emitter `prim` in the mirror plane `plane`, facing as the
/// emitter's reflection faces (a reflection turns a surface's handedness,
/// so two edges or corners swap).
pub(super) fn mirrored_emitter(
    prim: &crate::field::primitive::Primitive,
    plane: glam::Vec4,
) -> crate::field::primitive::Primitive {
    let n = plane.truncate();
    let vector = |v: Vec3| v - 2.0 * n.dot(v) * n;
    let kind = match prim.kind {
        PrimKind::Sphere { center, radius } => PrimKind::Sphere {
            center: reflect_point(center, plane),
            radius,
        },
        PrimKind::Quad {
            origin,
            edge_u,
            edge_v,
        } => PrimKind::Quad {
            origin: reflect_point(origin, plane),
            edge_u: vector(edge_v),
            edge_v: vector(edge_u),
        },
        PrimKind::Triangle {
            corners: [a, b, c],
            normals: [na, nb, nc],
        } => PrimKind::Triangle {
            corners: [
                reflect_point(a, plane),
                reflect_point(c, plane),
                reflect_point(b, plane),
            ],
            normals: [vector(na), vector(nc), vector(nb)],
        },
    };
    crate::field::primitive::Primitive { kind, ..*prim }
}

/// Whether point `q` on flat primitive `prim`'s plane lies within `margin`
/// of it.
pub(super) fn within_flat(prim: &crate::field::primitive::Primitive, q: Vec3, margin: f32) -> bool {
    match prim.kind {
        PrimKind::Quad {
            origin,
            edge_u,
            edge_v,
        } => {
            // Coordinates along the edges (dual basis in the plane), and the
            // margin in those units: its distance over the height between
            // opposite edges.
            let nn = edge_u.cross(edge_v);
            let area = nn.length();
            let rel = q - origin;
            let a = rel.dot(edge_v.cross(nn)) / edge_u.dot(edge_v.cross(nn));
            let b = rel.dot(nn.cross(edge_u)) / edge_v.dot(nn.cross(edge_u));
            let (ma, mb) = (
                margin * edge_v.length() / area,
                margin * edge_u.length() / area,
            );
            a >= -ma && a <= 1.0 + ma && b >= -mb && b <= 1.0 + mb
        }
        PrimKind::Triangle {
            corners: [a, b, c], ..
        } => crate::intersect::triangle_holds(a, b, c, q, margin),
        PrimKind::Sphere { .. } => false,
    }
}

/// Irradiance at every element from the emitters' images in flat mirrors
/// (`flat_mirrors`, by primitive): each image sampled as direct light, its
/// samples kept where the ray from the element meets the mirror inside it
/// and reaches the element and the emitter unblocked, weighted by the
/// mirror's `ks`. Only mirror and emitter pairs whose image the element can
/// see through the mirror at all are sampled.
pub fn sampled_mirrored(
    geo: &FieldGeometry,
    samples: u32,
    rays: &dyn SceneRays,
    flat_mirrors: &[bool],
) -> Vec<Vec3> {
    let images = MirrorImages {
        geo,
        rays,
        emitters: (0..geo.primitives.len())
            .filter(|&p| geo.material_of(p as u32).is_emitter())
            .map(|p| {
                let (c, r) = bounding_sphere(&geo.primitives[p]);
                (p, c, r)
            })
            .collect(),
        samples: samples.max(1),
        eps: crate::tolerance::surface_offset(geo.grid.radius),
    };
    let mirrors: Vec<usize> = (0..geo.primitives.len())
        .filter(|&p| flat_mirrors.get(p).is_some_and(|&m| m))
        .collect();
    let elements = &geo.elements;
    (0..elements.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|e| {
            if images.emitters.is_empty() || geo.material_of(elements.prim[e]).kd == Vec3::ZERO {
                return Vec3::ZERO;
            }
            let mut total = Vec3::ZERO;
            for &f in &mirrors {
                if f as u32 != elements.prim[e] {
                    images.add_through(e, f, &mut total);
                }
            }
            total
        })
        .collect()
}

/// What [`sampled_mirrored`] reads for every element: the scene, the
/// emitters with their bounding spheres, samples per image and the offset
/// off surfaces.
struct MirrorImages<'a> {
    geo: &'a FieldGeometry,
    rays: &'a dyn SceneRays,
    emitters: Vec<(usize, Vec3, f32)>,
    samples: u32,
    eps: f32,
}

/// A flat mirror as an element sees it.
struct MirrorSeen<'a> {
    index: usize,
    prim: &'a crate::field::primitive::Primitive,
    plane: glam::Vec4,
    /// The element's height above the mirror's plane.
    above: f32,
    /// Whether `ks` is read where each sample meets the mirror (a texture,
    /// a coat) rather than once.
    varies: bool,
}

impl MirrorImages<'_> {
    /// Adds to `total` the light element `e` receives from the emitters'
    /// images in flat mirror `f` (in emitter order).
    fn add_through(&self, e: usize, f: usize, total: &mut Vec3) {
        let (geo, eps) = (self.geo, self.eps);
        let elements = &geo.elements;
        let x = elements.position[e];
        let ng = geo.normal_at(elements.prim[e], x);
        let origin = x + ng * eps;
        let plane = geo.planes[f];
        let nf = plane.truncate();
        let above = nf.dot(origin) - plane.w;
        if above <= 0.0 {
            return; // behind the mirror
        }
        let mirror = &geo.primitives[f];
        let textured = geo
            .textures
            .object(mirror.object)
            .is_some_and(|o| o.ks.is_some());
        let coated = geo.material_of(f as u32).coat != Coat::None;
        let seen = MirrorSeen {
            index: f,
            prim: mirror,
            plane,
            above,
            varies: textured || coated,
        };
        let ks = match seen.varies {
            true => Vec3::ONE,
            false => geo.material_of(f as u32).ks,
        };
        for &(p, c, r) in &self.emitters {
            let height = nf.dot(c) - plane.w;
            if height <= -r {
                continue; // the emitter lies behind the mirror
            }
            // The line to the image's centre crosses the mirror
            // within the image's radius (seen from the element) of it?
            let image = reflect_point(c, plane);
            let s = above / (above + height.max(0.0) + 1e-12);
            let q = origin + (image - origin) * s;
            if !within_flat(mirror, q, r * s + eps) {
                continue;
            }
            let le = geo.materials[geo.primitives[p].object as usize].emission;
            let seed = hash(e as u32 ^ hash((f * 7919 + p) as u32 + 1));
            let sum = self.image_samples(e, origin, ng, &seen, p, seed);
            *total += ks * le * (sum / self.samples as f32);
        }
    }

    /// The sum over the samples of emitter `p`'s image in `mirror`, seen
    /// from `origin` (element `e`'s point lifted along `ng`), of the
    /// cosine-weighted, unblocked ones.
    fn image_samples(
        &self,
        e: usize,
        origin: Vec3,
        ng: Vec3,
        mirror: &MirrorSeen,
        p: usize,
        seed: u32,
    ) -> Vec3 {
        let (geo, eps) = (self.geo, self.eps);
        let n = geo.elements.normal[e];
        let nf = mirror.plane.truncate();
        let virtual_emitter = mirrored_emitter(&geo.primitives[p], mirror.plane);
        let mut sum = Vec3::ZERO;
        for i in 0..self.samples {
            let (u, v) = sample_2d(i, self.samples, seed);
            let Some((dir, dist, weight)) = sample_emitter(&virtual_emitter, origin, u, v) else {
                continue;
            };
            let towards = -nf.dot(dir);
            let cos = n.dot(dir);
            if cos <= 0.0 || ng.dot(dir) <= 0.0 || towards <= 0.0 {
                continue;
            }
            // Where the ray meets the mirror, and what is left of the path
            // to the emitter after the bounce.
            let to_mirror = mirror.above / towards;
            let q = origin + dir * to_mirror;
            let beyond = dist - to_mirror;
            if beyond <= eps || !within_flat(mirror.prim, q, 0.0) {
                continue;
            }
            let bounced = dir + 2.0 * towards * nf;
            if !self.rays.occluded(origin, dir, to_mirror - eps)
                && !self.rays.occluded(
                    q + nf * eps,
                    bounced,
                    crate::tolerance::short_of_light(beyond) - eps,
                )
            {
                let tint = match mirror.varies {
                    true => geo.material_at(mirror.index as u32, q).specular_at(towards),
                    false => Vec3::ONE,
                };
                sum += tint * (cos * weight);
            }
        }
        sum
    }
}

/// A sphere holding primitive `prim`.
pub(super) fn bounding_sphere(prim: &crate::field::primitive::Primitive) -> (Vec3, f32) {
    match prim.kind {
        PrimKind::Sphere { center, radius } => (center, radius),
        PrimKind::Quad {
            origin,
            edge_u,
            edge_v,
        } => (
            origin + 0.5 * (edge_u + edge_v),
            0.5 * (edge_u + edge_v).length().max((edge_u - edge_v).length()),
        ),
        PrimKind::Triangle {
            corners: [a, b, c], ..
        } => {
            let m = (a + b + c) / 3.0;
            (
                m,
                (a - m).length().max((b - m).length()).max((c - m).length()),
            )
        }
    }
}

/// One sample of emitter `prim` seen from `x`: direction, distance and
/// `1 / pdf` in solid angle (zero-weight samples return `None`).
pub fn sample_emitter(
    prim: &crate::field::primitive::Primitive,
    x: Vec3,
    u: f32,
    v: f32,
) -> Option<(Vec3, f32, f32)> {
    match prim.kind {
        PrimKind::Sphere { center, radius } => {
            if prim.flipped {
                return None;
            }
            let s = crate::sampling::toward_sphere(x, center, radius, u, v)?;
            Some((s.dir, s.dist, s.solid_angle))
        }
        PrimKind::Quad { .. } | PrimKind::Triangle { .. } => {
            planar_sample(prim, x, prim.point_on(u, v), prim.area())
        }
    }
}

pub(super) fn planar_sample(
    prim: &crate::field::primitive::Primitive,
    x: Vec3,
    y: Vec3,
    area: f32,
) -> Option<(Vec3, f32, f32)> {
    let to_y = y - x;
    let d2 = to_y.length_squared();
    let dist = d2.sqrt();
    let dir = to_y / dist;
    let cos_y = -prim.geometric_normal(y).dot(dir);
    (cos_y > 0.0).then(|| (dir, dist, area * cos_y / d2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    /// A floor, a strip of flat mirror at x = 1 (facing -x), a small sphere
    /// light of radiance `radiance` at `center`, and a tiny mirror out of
    /// the way.
    fn floor_mirror_and_light(center: Vec3, radius: f32, radiance: f32) -> crate::scene::Scene {
        use crate::scene::{Material, Object, Scene, Shape};
        let object = |shape, material| Object {
            name: "o".into(),
            shape,
            material,
            two_sided: false,
        };
        Scene::new(
            vec![
                object(
                    Shape::Rectangle {
                        origin: Vec3::new(-1.0, 0.0, -1.0),
                        edge_u: Vec3::new(0.0, 0.0, 2.0),
                        edge_v: Vec3::new(2.0, 0.0, 0.0),
                    },
                    Material::default(),
                ),
                // A strip of mirror at x = 1 facing -x, z in [-0.1, 0.1].
                object(
                    Shape::Rectangle {
                        origin: Vec3::new(1.0, 0.0, -0.1),
                        edge_u: Vec3::new(0.0, 0.0, 0.2),
                        edge_v: Vec3::new(0.0, 2.0, 0.0),
                    },
                    Material {
                        kd: Vec3::ZERO,
                        ks: Vec3::splat(0.8),
                        ..Material::default()
                    },
                ),
                object(
                    Shape::Sphere { center, radius },
                    Material {
                        kd: Vec3::ZERO,
                        emission: Vec3::splat(radiance),
                        ..Material::default()
                    },
                ),
                // A tiny mirror at x = -0.9 facing +x, out of the way.
                object(
                    Shape::Rectangle {
                        origin: Vec3::new(-0.9, 0.0, 0.8),
                        edge_u: Vec3::new(0.0, 0.1, 0.0),
                        edge_v: Vec3::new(0.0, 0.0, 0.1),
                    },
                    Material {
                        kd: Vec3::ZERO,
                        ks: Vec3::splat(0.8),
                        ..Material::default()
                    },
                ),
            ],
            vec![],
        )
        .unwrap()
    }

    /// A small sphere light seen in a flat mirror lights the floor as its
    /// image would: `ks pi L (r/d)^2 cos` (the irradiance of a sphere of
    /// radiance `L` and radius `r` at distance `d`, angle `cos` to the
    /// normal); where the line to the image passes beside the mirror, not at all.
    #[test]
    fn an_emitter_seen_in_a_flat_mirror_lights_as_its_image() {
        let (center, radius, radiance) = (Vec3::new(0.5, 0.5, 0.0), 0.05, 10.0);
        let scene = floor_mirror_and_light(center, radius, radiance);
        let geo = FieldGeometry::build(&scene, crate::field::FieldParams { n: 40, m: 4 }, &|_| {});
        let bvh = crate::field::bvh::Bvh::build(&scene);
        let rays = crate::build::BvhRays {
            bvh: &bvh,
            scene: &scene,
        };
        let flat = sampled_flat_mirrors(&geo, MIRROR_PAIRS);
        assert_eq!(flat.iter().filter(|&&m| m).count(), 2, "two flat mirrors");
        // Room for one mirror per element: the larger.
        let largest = sampled_flat_mirrors(&geo, geo.elements.len());
        assert_eq!(largest.iter().filter(|&&m| m).count(), 1);
        let kept = largest.iter().position(|&m| m).expect("one kept");
        assert!(geo.primitives[kept].area() > 0.3, "kept the strip");
        let lit = sampled_mirrored(&geo, 64, &rays, &flat);
        let floor_element_near = |p: Vec3| {
            (0..geo.elements.len())
                .filter(|&e| geo.elements.normal[e].y > 0.99)
                .min_by(|&a, &b| {
                    let da = (geo.elements.position[a] - p).length();
                    let db = (geo.elements.position[b] - p).length();
                    da.total_cmp(&db)
                })
                .expect("floor elements")
        };
        // In line with the mirror: lit as by the image.
        let e = floor_element_near(Vec3::new(0.3, 0.0, 0.0));
        let x = geo.elements.position[e];
        assert!(x.z.abs() < 0.06, "element at {x}");
        let to_image = Vec3::new(1.5, 0.5, 0.0) - x;
        let d = to_image.length();
        let expected = 0.8 * PI * radiance * (radius / d).powi(2) * (to_image.y / d);
        assert!(
            (lit[e].x - expected).abs() <= 0.02 * expected,
            "{} against {expected}",
            lit[e].x
        );
        // Beside it: the line to the image passes the strip's end.
        let e = floor_element_near(Vec3::new(0.3, 0.0, 0.6));
        assert_eq!(lit[e], Vec3::ZERO, "at {}", geo.elements.position[e]);
    }

    #[test]
    fn sphere_emitter_sample_weights_sum_to_solid_angle() {
        let prim = crate::field::primitive::Primitive {
            object: 0,
            kind: PrimKind::Sphere {
                center: Vec3::new(0.0, 0.0, 2.0),
                radius: 0.5,
            },
            flipped: false,
        };
        let (_, dist, w) = sample_emitter(&prim, Vec3::ZERO, 0.0, 0.0).unwrap();
        assert!((dist - 1.5).abs() < 1e-4);
        let expected = 2.0 * PI * (1.0 - (1.0f32 - 0.0625).sqrt());
        assert!((w - expected).abs() < 1e-5);
    }
}
