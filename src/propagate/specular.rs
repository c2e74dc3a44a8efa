//! The specular pull: each mirror, glossy or glass T-intersection takes
//! what arrives along its mirrored (refracted, lobe's) directions.

use super::direct::bounding_sphere;
use super::gather::arriving;
use super::share::Share;
use super::statics::{mirror_arriving, slotted};
use super::{share, PropagationParams, SceneRays, Unshot, CONE_SAMPLES};
use crate::field::specular::{Half3, Slots};
use crate::field::FieldGeometry;
use crate::sampling::{frame, glossy_directions, hash, sample_2d};
use crate::tolerance::depth_tolerance;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

/// Specular (and glossy) pull: every specular T-intersection copies `ks`
/// times the radiance arriving from its mirrored direction(s).
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
pub(super) fn specular_pull(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    sampled_emission: Option<&dyn SceneRays>,
    mut out_all: Vec<Vec<Half3>>,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> (Vec<Vec<Half3>>, Vec<Half3>) {
    out_all.resize_with(geo.subfields.len(), Vec::new);
    let lens: Vec<usize> = unshot.specular.iter().map(Vec::len).collect();
    let owner = pull_owners(geo, params, unshot, share);
    let rank = share.rank();
    let pull = Pull {
        geo,
        params,
        slots,
        unshot,
        sampled_emission,
        emitters: EmitterBounds::of(geo),
    };
    out_all.par_iter_mut().enumerate().for_each(|(k, out)| {
        // The unshot arrays have one entry per specular slot.
        let slot_count = unshot.specular[k].len();
        out.clear();
        if owner.get(k).is_some_and(|&o| o != rank) {
            progress(1);
            return;
        }
        out.resize(slot_count, Half3::default());
        progress(1);
        if slot_count > 0 {
            pull.subfield(k, out);
        }
    });
    if geo.partition.is_some() {
        // Each process keeps its own subfields' and receives only what its
        // sources read of the others'.
        let st = &unshot.statics;
        let asked = (&st.remote[..], &st.serve[..]);
        let remote =
            super::remote::exchange_specular(geo, share, &st.spec_bases, asked, &|k, s| {
                out_all[k][s]
            });
        return (out_all, remote);
    }
    share::complete(share, &mut out_all, &lens, &owner);
    (out_all, Vec::new())
}

/// Which process pulls each subfield (empty for one process): its work is
/// about its slots (a glossy slot reads a lobe of directions).
pub(super) fn pull_owners(
    geo: &FieldGeometry,
    params: &PropagationParams,
    unshot: &Unshot,
    share: &dyn Share,
) -> Vec<usize> {
    if let Some(part) = &geo.partition {
        return part.owner.iter().map(|&o| o as usize).collect();
    }
    if share.ranks() <= 1 {
        return Vec::new();
    }
    let work: Vec<u64> = (0..unshot.specular.len())
        .map(|k| {
            let per_slot = if unshot.statics.glossy_slots[k] {
                params.glossy_samples.max(1) as u64
            } else {
                1
            };
            1 + unshot.specular[k].len() as u64 * per_slot
        })
        .collect();
    share::split_by_weight(&work, share.ranks())
}

/// Bounding spheres of the emitters, to find the T-intersections whose
/// reflected beam can see one.
pub(super) struct EmitterBounds(pub(super) Vec<(Vec3, f32)>);

impl EmitterBounds {
    pub(super) fn of(geo: &FieldGeometry) -> Self {
        EmitterBounds(
            geo.primitives
                .iter()
                .enumerate()
                .filter(|(p, _)| geo.material_of(*p as u32).is_emitter())
                .map(|(_, prim)| bounding_sphere(prim))
                .collect(),
        )
    }

    /// Whether a cone of half-angle `cone` about `r` from `x` may meet an emitter.
    pub(super) fn may_see(&self, x: Vec3, r: Vec3, cone: f32) -> bool {
        self.0.iter().any(|&(c, rad)| {
            let v = c - x;
            let dist = v.length();
            dist <= rad || v.dot(r) / dist >= (cone + (rad / dist).asin()).min(PI).cos()
        })
    }
}

/// One cycle's specular pull: what each slot reads.
pub(super) struct Pull<'a> {
    pub(super) geo: &'a FieldGeometry,
    pub(super) params: &'a PropagationParams,
    pub(super) slots: &'a [Slots],
    pub(super) unshot: &'a Unshot,
    /// The scene, in the first bounce of the sampled emission.
    pub(super) sampled_emission: Option<&'a dyn SceneRays>,
    pub(super) emitters: EmitterBounds,
}

impl Pull<'_> {
    /// The new specular radiance of every slot of subfield `k` into `out`.
    pub(super) fn subfield(&self, k: usize, out: &mut [Half3]) {
        let (geo, unshot) = (self.geo, self.unshot);
        let st = &unshot.statics;
        if !unshot.emission && !st.glossy_slots[k] {
            // Only ideal mirrors here: each slot's source was found once for
            // all cycles, so walk the slots alone (no ray geometry needed).
            let mut cursor = 0;
            for (slot, t) in self.slots[k].tints().enumerate() {
                let ks = st.ks(geo, k, slot, t);
                out[slot] = Half3::new(ks * mirror_arriving(geo, unshot, k, slot, &mut cursor));
            }
            return;
        }
        let sub = &geo.subfields[k];
        let cone = (geo.directions.get(k).weight / PI).sqrt();
        let mut spec_cursor = 0;
        let mut remote = RemoteCursor::default();
        let mut glass_sources = st.glass[k].iter();
        for (i, j, t, slot) in slotted(sub, &self.slots[k]) {
            let material = geo.material_of(sub.primitive(t));
            if !unshot.emission && !material.is_glossy() && material.glass().is_none() {
                // Ideal mirror: its source was found once for all cycles.
                let l = mirror_arriving(geo, unshot, k, slot as usize, &mut spec_cursor);
                out[slot as usize] = Half3::new(st.ks(geo, k, slot as usize, t) * l);
                continue;
            }
            let sources = match material.glass() {
                Some(_) => glass_sources.next(),
                None => None,
            };
            if let (Some(glass), Some(sources), false) =
                (material.glass(), sources, unshot.emission)
            {
                // Glass after the first cycle: both sources were found once.
                let mut l = st.ks(geo, k, slot as usize, t) * sources.reflected.unshot(geo, unshot);
                l += glass.kt * sources.through * sources.refracted.unshot(geo, unshot);
                out[slot as usize] = Half3::new(l);
                continue;
            }
            if self.sampled_emission.is_some() && material.glass().is_some() {
                // The emitters' light through glass alone reaches the
                // diffuse surfaces by photons and shadow rays instead
                // (caustics): the field leaves it out, or they would see
                // it twice.
                continue;
            }
            let l = self.slot_light(k, (i, j, t), slot as usize, cone, &mut remote);
            out[slot as usize] = Half3::new(l);
        }
    }

    /// The light leaving T-intersection `t` of ray `(i, j)` of subfield
    /// `k` (specular slot `slot`, direction cell of half-angle `cone`) that
    /// is found by looking it up: a glossy lobe's, a mirror's in the first
    /// bounce, glass's both ways. A partitioned build's lobe samples in
    /// other processes' subfields read the sources resolved once, walked
    /// by `remote` (slots in order).
    pub(super) fn slot_light(
        &self,
        k: usize,
        (i, j, t): (i32, i32, usize),
        slot: usize,
        cone: f32,
        remote: &mut RemoteCursor,
    ) -> Vec3 {
        let geo = self.geo;
        let prim_id = geo.subfields[k].primitive(t);
        let material = geo.material_of(prim_id);
        let (x, n) = geo.surface_at(k, i, j, t);
        let leaving = geo.leaving(k, t);
        let at = Arrival {
            k,
            t,
            x,
            cone,
            glossy: material.is_glossy(),
        };
        let lookup = |r: Vec3| self.arriving_at(&at, r, n, prim_id);
        // The mean over the lobe's samples (a sample below the surface
        // counts as dark), or the one mirrored direction.
        let (sum, taken) = if material.is_glossy() {
            let count = self.params.glossy_samples.max(1);
            // Samples in other processes' subfields, after the first bounce.
            let remote_reads = geo.partition.is_some() && self.sampled_emission.is_none();
            let sum = lobe_directions(geo, (k, t), n, material.glossiness, count)
                .filter_map(|r| {
                    if remote_reads && !geo.holds(geo.directions.nearest(r).index as usize) {
                        Some(remote.next(geo, self.unshot, k))
                    } else {
                        lookup(r)
                    }
                })
                .fold(Vec3::ZERO, |a, l| a + l);
            (sum, count)
        } else {
            let r = 2.0 * leaving.dot(n) * n - leaving;
            (lookup(r).unwrap_or(Vec3::ZERO), 1)
        };
        let mut l = self.unshot.statics.ks(geo, k, slot, t) * sum / taken as f32;
        if let Some(glass) = material.glass() {
            // Glass also passes the light arriving along the refracted
            // direction at the other side of its surface (its twin).
            let flipped = geo.primitives[prim_id as usize].flipped;
            let twin = geo.twins[prim_id as usize];
            if let Some((far, factor)) = glass.transmitted(leaving, n, flipped) {
                if twin != crate::field::primitive::NO_TWIN {
                    l += factor * self.arriving_at(&at, far, -n, twin).unwrap_or(Vec3::ZERO);
                }
            }
        }
        l
    }

    /// The light arriving at `at.x` from direction `r` on the side of normal
    /// `n` (of primitive side `prim_id`), as the field or, in the first
    /// bounce, the emitters give it: `None` where the field has no
    /// T-intersection there.
    pub(super) fn arriving_at(&self, at: &Arrival, r: Vec3, n: Vec3, prim_id: u32) -> Option<Vec3> {
        let geo = self.geo;
        let origin = at.x + n * crate::tolerance::surface_offset(geo.grid.radius);
        if let Some(scene) = self.sampled_emission {
            // First bounce of the emission: the reflected beam stands for
            // the cone of its direction cell, so average the emitters over
            // that cone instead of reading one quantised ray (which would
            // break a small emitter's reflection into blobs).
            if !self.emitters.may_see(at.x, r, at.cone) {
                return Some(Vec3::ZERO);
            }
            if at.glossy {
                return Some(scene.emission_seen(origin, r));
            }
            let seed = hash(at.k as u32 ^ hash(at.t as u32 ^ 0x51ed));
            return Some(emission_in_cone(scene, origin, n, r, at.cone, seed));
        }
        let o = geo.directions.nearest(r);
        let tol = depth_tolerance(geo.grid.h, r.dot(n));
        arriving(geo, self.slots, self.unshot, o, at.x, prim_id, tol, &[])
    }
}

/// The directions of the `count` samples of the glossy lobe (roughness
/// `glossiness`) of T-intersection `t` of subfield `k`, about its normal
/// `n`: the same for the pull and for the sources resolved once.
#[inline]
pub(super) fn lobe_directions(
    geo: &FieldGeometry,
    (k, t): (usize, usize),
    n: Vec3,
    glossiness: f32,
    count: u32,
) -> impl Iterator<Item = Vec3> {
    let seed = hash(k as u32 ^ hash(t as u32));
    glossy_directions(n, geo.leaving(k, t), glossiness, count.max(1), seed)
}

/// Where a subfield's pull is among its glossy lobe samples that read
/// other processes' subfields ([`Statics::glossy`], resolved once).
///
/// [`Statics::glossy`]: super::statics::Statics
#[derive(Default)]
pub(super) struct RemoteCursor {
    /// The next sample.
    at: usize,
    /// The next of the sparse specular sources.
    specular: usize,
}

impl RemoteCursor {
    /// The unshot light the next such sample of subfield `k` reads.
    fn next(&mut self, geo: &FieldGeometry, unshot: &Unshot, k: usize) -> Vec3 {
        let st = &unshot.statics;
        let i = self.at;
        self.at += 1;
        let sparse = &st.glossy_specular[k];
        while self.specular < sparse.len() && (sparse[self.specular].0 as usize) < i {
            self.specular += 1;
        }
        let specular = match sparse.get(self.specular) {
            Some(&(s, g)) if s as usize == i => g,
            _ => super::statics::NO_SOURCE,
        };
        let element = st.glossy[k].get(i);
        super::statics::Source { element, specular }.unshot(geo, unshot)
    }
}

/// Where a pulled slot reads its light: T-intersection `t` of subfield
/// `k`, at `x`, its direction cell's half-angle `cone`, and whether it is
/// glossy (a lobe's sample reads one ray, not a cone).
pub(super) struct Arrival {
    pub(super) k: usize,
    pub(super) t: usize,
    pub(super) x: Vec3,
    pub(super) cone: f32,
    pub(super) glossy: bool,
}

/// The mean emission seen from `origin` over the cone of half-angle `cone`
/// about `r` ([`CONE_SAMPLES`] rays; those below the surface of normal `n`
/// count as dark).
pub(super) fn emission_in_cone(
    scene: &dyn SceneRays,
    origin: Vec3,
    n: Vec3,
    r: Vec3,
    cone: f32,
    seed: u32,
) -> Vec3 {
    let mut sum = Vec3::ZERO;
    let (a, b) = frame(r);
    for s in 0..CONE_SAMPLES {
        let (u, v) = sample_2d(s, CONE_SAMPLES, seed);
        let cos_t = 1.0 - u * (1.0 - cone.cos());
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = 2.0 * PI * v;
        let w = a * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + r * cos_t;
        if w.dot(n) > 0.0 {
            sum += scene.emission_seen(origin, w);
        }
    }
    sum / CONE_SAMPLES as f32
}
