//! Radiance propagation through the field in progressive-refinement cycles
//! (paper section 4), with the energy books of every cycle.
//!
//! Owns the radiance state: irradiance per diffuse element and specular
//! radiance per T-intersection of a specular object. The outgoing radiance of
//! any T-intersection is derived from them (`emission + kd/pi E + S`), so the
//! field stores no radiance twice.
//!
//! Two transports share the same cycle structure:
//! - [`Transport::Paper`]: the paper's push. Every ray carrying unshot
//!   radiance deposits its power into the accumulator of the element nearest
//!   the receiver's normal (with the cycle-number trick instead of a reset
//!   pass) and into the ray nearest the mirrored (or, glossy, a cone of)
//!   direction(s).
//! - [`Transport::Smooth`] (default): a pull. Each element gathers the unshot
//!   radiance arriving along every direction of the set through its own
//!   point (each direction sampled exactly once: no moire), and each specular
//!   T-intersection copies `ks` times the radiance arriving from its mirrored
//!   direction (no double counting, no holes).
//!
//! With [`DirectLighting::Sampled`] (default) the first diffuse bounce from
//! the emitters is computed by sampling the emitters with shadow rays instead
//! of through the field's quantised directions, and so is the light of the
//! emitters' images in flat mirrors ([`sampled_mirrored`]), which the next
//! gather then leaves out of what it reads off those mirrors.

#[cfg(feature = "mpi")]
pub mod distributed;

use crate::field::directions::Oriented;
use crate::field::primitive::PrimKind;
use crate::field::{depth_tolerance, FieldGeometry, NO_ELEMENT, SAME};
use crate::sampling::{frame, glossy_directions, hash, sample_2d};
use crate::scene::Coat;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

mod caustics;
mod driver;
pub mod share;

pub use driver::{propagate, Propagation};
pub use share::{Alone, Share};

/// Marks a T-intersection without specular storage.
pub const NO_SLOT: u32 = u32::MAX;
/// Directions are processed in this many fixed chunks, each with its own
/// accumulation buffer, summed in order: the result is independent of the
/// number of threads.
const CHUNKS: usize = 4;
/// Samples of the cone of a direction cell when prefiltering reflected emission.
const CONE_SAMPLES: u32 = 16;

/// How radiance moves between surfaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Transport {
    /// The paper's push into nearest-normal accumulators and nearest reflected rays.
    Paper,
    /// Gather per element over all directions; specular pull.
    #[default]
    Smooth,
}

/// How the first bounce from the emitters is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum DirectLighting {
    /// Through the field like every other bounce (the paper).
    Field,
    /// By sampling the emitters with shadow rays.
    #[default]
    Sampled,
}

/// Settings of a propagation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropagationParams {
    /// Transport.
    pub transport: Transport,
    /// First bounce.
    pub direct: DirectLighting,
    /// Stop when the unshot power falls below this fraction of the emitted power.
    pub threshold: f32,
    /// Stop after this many cycles (cycle 0 is the emission).
    pub max_cycles: u32,
    /// Shadow-ray samples per element and emitter for sampled direct light.
    pub direct_samples: u32,
    /// Samples of a glossy lobe.
    pub glossy_samples: u32,
    /// Smooth transport: from the third gather on, read every this-many-th
    /// direction, from the fifth every twice-this-many-th (1 = all).
    pub late_stride: usize,
}

impl Default for PropagationParams {
    fn default() -> Self {
        PropagationParams {
            transport: Transport::Smooth,
            direct: DirectLighting::Sampled,
            threshold: 0.01,
            max_cycles: 50,
            direct_samples: 64,
            glossy_samples: 8,
            late_stride: 4,
        }
    }
}

/// The energy books of one cycle (RGB power, W).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleReport {
    /// Cycle number (0 = emission).
    pub cycle: u32,
    /// Power that was unshot at the start of the cycle and was shot.
    pub shot: Vec3,
    /// Power absorbed by the receivers, summed at the receivers.
    pub absorbed: Vec3,
    /// Power that left the scene.
    pub escaped: Vec3,
    /// Power received and waiting to be shot in the next cycle.
    pub unshot: Vec3,
    /// What the books do not account for: `shot - absorbed - escaped -
    /// unshot`, light that met no receiver that records it (back faces,
    /// black surfaces) and the discretisation's error.
    pub residual: Vec3,
    /// Wall time of the cycle in seconds.
    pub seconds: f64,
}

/// The propagated radiance of a field.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Radiance {
    /// Total irradiance received by each element over all cycles (emission excluded).
    pub irradiance: Vec<Vec3>,
    /// Per subfield, the slot of each T-intersection in `specular`.
    pub slots: Vec<Slots>,
    /// Per subfield, total specular radiance leaving each slotted T-intersection.
    pub specular: Vec<Vec<Half3>>,
}

impl Radiance {
    /// No light yet, shaped for `geo`: what a field holds before propagation.
    pub fn zero(geo: &FieldGeometry) -> Self {
        let slots = specular_slots(geo);
        let specular = slots
            .iter()
            .map(|s| vec![Half3::default(); s.len()])
            .collect();
        Radiance {
            irradiance: vec![Vec3::ZERO; geo.elements.len()],
            slots,
            specular,
        }
    }
}

/// Exact ray queries against the scene (a BVH), used where the first bounce
/// from the emitters is sampled rather than read off the field.
pub trait SceneRays: Sync {
    /// Whether anything blocks the segment `origin + t dir`, `0 < t < t_max`.
    fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32) -> bool;
    /// What of the light along the segment `origin + t dir`, `0 < t <
    /// t_max`, passes it, per channel: 1 where nothing is in the way, 0 where
    /// an opaque surface or solid glass (which bends the light away: its
    /// caustics are traced as photons) is, and through thin glass panes the
    /// product of their transmittances (light passes them unbent).
    fn transmittance(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Vec3 {
        if self.occluded(origin, dir, t_max) {
            Vec3::ZERO
        } else {
            Vec3::ONE
        }
    }
    /// The emitted radiance of the first surface along the ray (zero if it
    /// does not emit towards the ray's origin or nothing is hit).
    fn emission_seen(&self, origin: Vec3, dir: Vec3) -> Vec3;
    /// The first surface along the ray: its object, the point, and its
    /// geometric front normal there.
    fn first_surface(&self, origin: Vec3, dir: Vec3) -> Option<(u32, Vec3, Vec3)>;
}

/// Progress ticks one propagation cycle reports.
pub fn cycle_steps(geo: &FieldGeometry) -> u64 {
    (CHUNKS + geo.subfields.len()) as u64
}

/// The specular slots of one subfield: which T-intersections belong to
/// specular objects and, for those, their index into the subfield's specular
/// radiance. A bit per T-intersection plus a running count per 64 bits.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Slots {
    mask: Vec<u64>,
    rank: Vec<u32>,
    count: u32,
}

impl Slots {
    /// Slots for the T-intersections whose bit is set in `mask` (64 per word).
    pub fn from_mask(mask: Vec<u64>) -> Self {
        let mut rank = Vec::with_capacity(mask.len());
        let mut count = 0u32;
        for m in &mask {
            rank.push(count);
            count += m.count_ones();
        }
        Slots { mask, rank, count }
    }

    /// The slot of T-intersection `t`, or [`NO_SLOT`].
    #[inline]
    pub fn get(&self, t: usize) -> u32 {
        let (word, bit) = (t >> 6, t & 63);
        let m = self.mask[word];
        if (m >> bit) & 1 == 0 {
            NO_SLOT
        } else {
            self.rank[word] + (m & ((1u64 << bit) - 1)).count_ones()
        }
    }

    /// The T-intersections that have slots, ascending (slot `i` is the `i`-th).
    pub fn tints(&self) -> impl Iterator<Item = usize> + '_ {
        self.mask.iter().enumerate().flat_map(|(w, &m)| {
            let mut bits = m;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    w * 64 + b
                })
            })
        })
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.count as usize
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Bytes used.
    pub fn bytes(&self) -> usize {
        self.mask.len() * 8 + self.rank.len() * 4
    }
}

/// Assigns specular slots to the T-intersections of specular objects.
pub fn specular_slots(geo: &FieldGeometry) -> Vec<Slots> {
    geo.subfields
        .par_iter()
        .map(|sub| Slots::from_mask(sub.prim_mask(|p| geo.material_of(p).is_specular())))
        .collect()
}

/// Bytes the radiance state needs during propagation for `tints`
/// T-intersections of which `specular_share` belong to specular objects
/// and `glass_share` to glass, with `elements` elements.
pub fn propagation_bytes(tints: u64, specular_share: f64, glass_share: f64, elements: u64) -> u64 {
    // Slot bits and ranks: 0.19 bytes per T-intersection.
    let slots = tints / 5;
    // Per specular T-intersection: total, unshot and next radiance (half
    // floats, 6 bytes each) and a share of the mirror sources (dense for
    // ideal mirrors, none for glossy slots): 20 bytes as measured at the
    // peak on paper_a_front (n = 40 to 300), whose specular slots are mostly
    // ideal mirrors.
    let specular = (20.0 * specular_share * tints as f64) as u64;
    // Per glass slot: its two sources and the refracted share, found once,
    // and 12 bytes more than the 20 above, as measured at the peak on
    // tests/data/glass/glass_box.xml (n = 300, m = 16: 1.22 GiB, where 20
    // bytes per slot alone estimated 1.16).
    let glass_slot = std::mem::size_of::<GlassSources>() as f64 + 12.0;
    let glass = (glass_slot * glass_share * tints as f64) as u64;
    // Per element: total, unshot and next irradiance, étendue and hemisphere,
    // and one accumulator (12 + 4 bytes) per gather chunk.
    let elems = elements * (12 * 3 + 12 + 16 * CHUNKS as u64);
    slots + specular + glass + elems
}

/// The cycle a gather computes, and arrays to reuse for its output.
struct NextCycle {
    number: u32,
    spare: Vec<Vec<Half3>>,
}

/// What the current cycle shoots: the unshot irradiance per element and the
/// unshot specular radiance per slot, plus whether emission is still unshot.
struct Unshot {
    irradiance: Vec<Vec3>,
    /// Half floats: the unshot light only needs to reach the next cycle,
    /// and a frame's worth of specular radiance is the largest array.
    specular: Vec<Vec<Half3>>,
    emission: bool,
    /// Whether the specular light is the emission's first reflection, found
    /// by sampling the emitters: the next gather then takes what reaches the
    /// diffuse receivers by way of flat mirrors from [`sampled_mirrored`]
    /// instead of the field.
    mirrored_emission: bool,
    /// The power the lights that are no surface (point, spot, directional,
    /// the environment) brought straight to the elements in the cycle
    /// that made this (zero after the first): what they shot, for the books.
    delivered: Vec3,
    statics: std::sync::Arc<Statics>,
}

/// What the hot loops need of a primitive's material, in one cache line.
struct Shade {
    kd_over_pi: Vec3,
    emission: Vec3,
    diffuse: bool,
    specular: bool,
}

/// An RGB triple in half floats (6 bytes): how specular radiance is held in
/// memory and in the file.
#[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(transparent)]
pub struct Half3([half::f16; 3]);

impl Half3 {
    /// Rounds `v` to half floats.
    #[inline]
    pub fn new(v: Vec3) -> Self {
        Half3(v.to_array().map(half::f16::from_f32))
    }
    /// The value as single floats.
    #[inline(always)]
    pub fn get(self) -> Vec3 {
        Vec3::new(self.0[0].to_f32(), self.0[1].to_f32(), self.0[2].to_f32())
    }
    /// The three half floats' bit patterns.
    pub fn bits(self) -> [u16; 3] {
        self.0.map(half::f16::to_bits)
    }
    /// From three half floats' bit patterns.
    pub fn from_bits(bits: [u16; 3]) -> Self {
        Half3(bits.map(half::f16::from_bits))
    }
}

/// Values converted per batch by the slice helpers below (a multiple of 3).
const HALF_BATCH: usize = 768;

/// Calls `f` with the values of `values` as single floats, a batch at a
/// time (`3 * n` floats for `n` values): the conversions run vectorised
/// instead of one call per channel.
fn for_each_batch(values: &[Half3], mut f: impl FnMut(&[f32])) {
    use half::slice::HalfFloatSliceExt;
    let halves: &[half::f16] = bytemuck::cast_slice(values);
    let mut buf = [0.0f32; HALF_BATCH];
    for chunk in halves.chunks(HALF_BATCH) {
        let out = &mut buf[..chunk.len()];
        chunk.convert_to_f32_slice(out);
        f(out);
    }
}

/// The sum of `values` in order (as `values.iter().map(Half3::get).sum()`).
fn sum_half3(values: &[Half3]) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for_each_batch(values, |b| {
        for c in b.chunks_exact(3) {
            sum += Vec3::new(c[0], c[1], c[2]);
        }
    });
    sum
}

/// `total[i] += add[i]` for every `i`, rounded to half floats.
fn add_half3(total: &mut [Half3], add: &[Half3]) {
    use half::slice::HalfFloatSliceExt;
    let totals: &mut [half::f16] = bytemuck::cast_slice_mut(total);
    let mut at = 0;
    for_each_batch(add, |b| {
        let t = &mut totals[at..at + b.len()];
        let mut sum = [0.0f32; HALF_BATCH];
        let sum = &mut sum[..b.len()];
        t.convert_to_f32_slice(sum);
        for (s, a) in sum.iter_mut().zip(b) {
            *s += a;
        }
        t.convert_from_f32_slice(sum);
        at += b.len();
    });
}

/// What never changes between cycles: per-primitive shading, the étendue
/// (`sum h^2 dw`) each element's outgoing radiance is carried on, the slots
/// whose light leaves the scene, and each mirror T-intersection's source.
struct Statics {
    shades: Vec<Shade>,
    /// Per element: étendue of the T-intersections linked to it, and of those that escape.
    element_etendue: Vec<(f32, f32)>,
    /// Per subfield: specular slots whose light leaves the scene.
    slot_escapes: Vec<Vec<u32>>,
    /// Emitted power and the part of it that escapes at once.
    emitted: (Vec3, Vec3),
    /// Per subfield, per specular slot: for an ideal mirror, the element of
    /// the source of the light arriving from the mirrored direction (its
    /// diffuse part), resolved once; [`NO_SOURCE`] for none or a glossy slot.
    mirror: Vec<Vec<u32>>,
    /// Per subfield, ascending by slot: the mirror slots whose source is
    /// itself specular, with the source's global specular slot (few: only
    /// where one specular object sees another).
    mirror_specular: Vec<Vec<(u32, u32)>>,
    /// Per subfield: whether any specular slot is glossy or glass (else
    /// all are ideal mirrors, whose sources are resolved once).
    glossy_slots: Vec<bool>,
    /// Per subfield, per glass slot in slot order: its two sources,
    /// resolved once (empty without glass).
    glass: Vec<Vec<GlassSources>>,
    /// Global index of each subfield's first specular slot.
    spec_bases: Vec<u32>,
    /// Per element: `sum_k |n . w_k| dw_k` over all directions (about pi).
    hemisphere: Vec<f32>,
    /// Per element of a textured field: its albedo over pi (its footprint's
    /// mean); empty without textures, when each primitive's shade has it.
    element_kd_over_pi: Vec<Vec3>,
    /// Per subfield, per specular slot of a field with a textured specular
    /// reflectance: `ks` read at the slot's point; empty otherwise, when
    /// each primitive's material has it.
    slot_ks: Vec<Vec<Half3>>,
}

/// Per subfield: each ideal mirror slot's source element, the sparse
/// mirror slots whose source is specular (with its global slot), whether
/// any slot is looked up each cycle (glossy or glass), and each glass
/// slot's sources, all resolved once.
#[allow(clippy::type_complexity)] // the four per-subfield tables of `Statics`
fn slot_sources(
    geo: &FieldGeometry,
    shades: &[Shade],
    slots: &[Slots],
    spec_bases: &[u32],
) -> (
    Vec<Vec<u32>>,
    Vec<Vec<(u32, u32)>>,
    Vec<bool>,
    Vec<Vec<GlassSources>>,
) {
    let h = geo.grid.h;
    // Per subfield: each slot's source element, the sparse specular
    // sources, whether any slot is looked up each cycle, the glass sources.
    type Sources = ((Vec<u32>, Vec<(u32, u32)>), (bool, Vec<GlassSources>));
    let resolve = |source| Source::of(geo, shades, slots, spec_bases, source);
    let sources: Vec<Sources> = geo
        .subfields
        .par_iter()
        .enumerate()
        .map(|(k, sub)| {
            let mut elements = Vec::with_capacity(slots[k].len());
            let mut specular = Vec::new();
            let mut glossy = false;
            let mut glass = Vec::new();
            for (i, j, t, slot) in slotted(sub, &slots[k]) {
                let prim_id = sub.primitive(t);
                let material = geo.material_of(prim_id);
                if material.is_glossy() || material.glass().is_some() {
                    elements.push(NO_SOURCE);
                    glossy = true;
                    if material.glass().is_some() {
                        glass.push(GlassSources::of(geo, k, (i, j, t), &resolve));
                    }
                    continue;
                }
                let (x, n) = geo.surface_at(k, i, j, t);
                let leaving = geo.leaving(k, t);
                let r = 2.0 * leaving.dot(n) * n - leaving;
                let o = geo.directions.nearest(r);
                let source =
                    arriving_source(geo, o, x, prim_id, depth_tolerance(h, r.dot(n))).flatten();
                // Resolve the source to what its outgoing light is made of.
                let source = resolve(source);
                if source.specular != NO_SOURCE {
                    specular.push((slot, source.specular));
                }
                elements.push(source.element);
            }
            ((elements, specular), (glossy, glass))
        })
        .collect();
    let ((mirror, mirror_specular), (glossy_slots, glass)) = sources.into_iter().unzip();
    (mirror, mirror_specular, glossy_slots, glass)
}

/// Each element's étendue (of all its T-intersections, and of those whose
/// light leaves the scene) and the emitted power (all, and what escapes at
/// once), summed over [`CHUNKS`] fixed chunks of directions in order.
fn etendue_and_emission(geo: &FieldGeometry, shades: &[Shade]) -> (Vec<(f32, f32)>, (Vec3, Vec3)) {
    let h2 = geo.grid.h * geo.grid.h;
    let count = geo.elements.len();
    let k_count = geo.subfields.len();
    let chunk_len = k_count.div_ceil(CHUNKS);
    // Per chunk: each element's étendue (all, escaping), emitted power, escaped emission.
    type Partial = (Vec<(f32, f32)>, Vec3, Vec3);
    let partial: Vec<Partial> = (0..CHUNKS)
        .into_par_iter()
        .map(|c| {
            let mut etendue = vec![(0.0f32, 0.0f32); count];
            let (mut emitted, mut escaped) = (Vec3::ZERO, Vec3::ZERO);
            for k in (c * chunk_len)..((c + 1) * chunk_len).min(k_count) {
                let sub = &geo.subfields[k];
                let w = h2 * geo.directions.get(k).weight;
                for (_, _, range) in sub.rays() {
                    for t in range.clone() {
                        let gone = sub.partner(t, &range).is_none();
                        let e = sub.element(t);
                        if e != NO_ELEMENT {
                            etendue[e as usize].0 += w;
                            if gone {
                                etendue[e as usize].1 += w;
                            }
                        }
                        let le = shades[sub.primitive(t) as usize].emission;
                        emitted += le * w;
                        if gone {
                            escaped += le * w;
                        }
                    }
                }
            }
            (etendue, emitted, escaped)
        })
        .collect();
    let mut element_etendue = vec![(0.0f32, 0.0f32); count];
    let mut emitted = (Vec3::ZERO, Vec3::ZERO);
    for (et, em, es) in partial {
        for (a, b) in element_etendue.iter_mut().zip(et) {
            a.0 += b.0;
            a.1 += b.1;
        }
        emitted.0 += em;
        emitted.1 += es;
    }
    (element_etendue, emitted)
}

fn statics_of(geo: &FieldGeometry, slots: &[Slots]) -> Statics {
    let shades: Vec<Shade> = (0..geo.primitives.len())
        .map(|p| {
            let m = geo.material_of(p as u32);
            Shade {
                kd_over_pi: m.kd / PI,
                emission: m.emission,
                diffuse: m.kd != Vec3::ZERO,
                specular: m.is_specular(),
            }
        })
        .collect();
    let k_count = geo.subfields.len();
    let (element_etendue, emitted) = etendue_and_emission(geo, &shades);
    let slot_escapes = geo
        .subfields
        .par_iter()
        .enumerate()
        .map(|(k, sub)| {
            let mut list = Vec::new();
            for (_, _, range) in sub.rays() {
                for t in range.clone() {
                    if slots[k].get(t) != NO_SLOT && sub.partner(t, &range).is_none() {
                        list.push(slots[k].get(t));
                    }
                }
            }
            list
        })
        .collect();
    let mut spec_bases = Vec::with_capacity(k_count);
    let mut next = 0u32;
    for s in slots {
        spec_bases.push(next);
        next += s.len() as u32;
    }
    let (mirror, mirror_specular, glossy_slots, glass) =
        slot_sources(geo, &shades, slots, &spec_bases);
    let hemisphere = geo
        .elements
        .normal
        .par_iter()
        .map(|n| {
            geo.directions
                .directions()
                .iter()
                .map(|d| n.dot(d.w).abs() * d.weight)
                .sum()
        })
        .collect();
    Statics {
        hemisphere,
        element_kd_over_pi: geo.textures.element_kd.iter().map(|kd| *kd / PI).collect(),
        slot_ks: slot_ks_of(geo, slots),
        shades,
        element_etendue,
        slot_escapes,
        emitted,
        mirror,
        mirror_specular,
        glossy_slots,
        glass,
        spec_bases,
    }
}

/// What a slot's light arrives from, resolved to what that light is made
/// of: the source's element (its diffuse part) and its global specular
/// slot, each [`NO_SOURCE`] for none.
#[derive(Debug, Clone, Copy)]
struct Source {
    element: u32,
    specular: u32,
}

impl Source {
    /// The source T-intersection `p` of subfield `k2` (`None`: nothing).
    fn of(
        geo: &FieldGeometry,
        shades: &[Shade],
        slots: &[Slots],
        spec_bases: &[u32],
        source: Option<(usize, usize)>,
    ) -> Source {
        let mut out = Source {
            element: NO_SOURCE,
            specular: NO_SOURCE,
        };
        if let Some((k2, p)) = source {
            let sub2 = &geo.subfields[k2];
            if shades[sub2.primitive(p) as usize].diffuse {
                out.element = sub2.element(p);
            }
            let slot2 = slots[k2].get(p);
            if slot2 != NO_SLOT {
                out.specular = spec_bases[k2] + slot2;
            }
        }
        out
    }

    /// The unshot light this source sends (no emission: not for the first
    /// cycle), its diffuse part and then its specular part.
    #[inline]
    fn unshot(&self, geo: &FieldGeometry, unshot: &Unshot) -> Vec3 {
        let st = &unshot.statics;
        let mut l = Vec3::ZERO;
        if self.element != NO_SOURCE {
            let shade = &st.shades[geo.elements.prim[self.element as usize] as usize];
            l += st.kd_over_pi(shade, self.element as usize)
                * unshot.irradiance[self.element as usize];
        }
        if self.specular != NO_SOURCE {
            let (k2, s2) = st.locate(self.specular);
            l += unshot.specular[k2][s2].get();
        }
        l
    }
}

/// A glass slot's sources, resolved once: along its mirrored direction and
/// along its refracted one at its twin, and the refracted light's factor
/// before `kt` (`(1 - F) / eta^2`, 0 under total internal reflection).
#[derive(Debug, Clone, Copy)]
struct GlassSources {
    reflected: Source,
    refracted: Source,
    through: f32,
}

impl GlassSources {
    /// The sources of glass T-intersection `t` of ray `(i, j)` of subfield `k`.
    fn of(
        geo: &FieldGeometry,
        k: usize,
        (i, j, t): (i32, i32, usize),
        resolve: &impl Fn(Option<(usize, usize)>) -> Source,
    ) -> GlassSources {
        let prim_id = geo.subfields[k].primitive(t);
        let (x, n) = geo.surface_at(k, i, j, t);
        let leaving = geo.leaving(k, t);
        let source_along = |r: Vec3, n: Vec3, prim: u32| {
            let o = geo.directions.nearest(r);
            resolve(
                arriving_source(geo, o, x, prim, depth_tolerance(geo.grid.h, r.dot(n))).flatten(),
            )
        };
        let reflected = source_along(2.0 * leaving.dot(n) * n - leaving, n, prim_id);
        let none = Source {
            element: NO_SOURCE,
            specular: NO_SOURCE,
        };
        let twin = geo.twins[prim_id as usize];
        let glass = geo.material_of(prim_id).glass().copied();
        let flipped = geo.primitives[prim_id as usize].flipped;
        match glass.and_then(|g| g.transmitted_share(leaving, n, flipped)) {
            Some((far, through)) if twin != crate::field::primitive::NO_TWIN => GlassSources {
                reflected,
                refracted: source_along(far, -n, twin),
                through,
            },
            _ => GlassSources {
                reflected,
                refracted: none,
                through: 0.0,
            },
        }
    }
}

/// The unshot light arriving at ideal-mirror slot `slot` of subfield `k`
/// from its source (found once, in the statics), before `ks`: the source's
/// diffuse part through its element and, where the source is itself
/// specular, its unshot specular radiance. `cursor` walks the subfield's
/// sparse specular sources, so slots must come in ascending order.
#[inline]
fn mirror_arriving(
    geo: &FieldGeometry,
    unshot: &Unshot,
    k: usize,
    slot: usize,
    cursor: &mut usize,
) -> Vec3 {
    let st = &unshot.statics;
    let element = st.mirror[k][slot];
    let mut l = Vec3::ZERO;
    if element != NO_SOURCE {
        let shade = &st.shades[geo.elements.prim[element as usize] as usize];
        l += st.kd_over_pi(shade, element as usize) * unshot.irradiance[element as usize];
    }
    let sources = &st.mirror_specular[k];
    while *cursor < sources.len() && (sources[*cursor].0 as usize) < slot {
        *cursor += 1;
    }
    if let Some(&(_, spec)) = sources.get(*cursor).filter(|&&(s, _)| s as usize == slot) {
        let (k2, s2) = st.locate(spec);
        l += unshot.specular[k2][s2].get();
    }
    l
}

/// `(i, j, t, slot)` for every T-intersection `t` of ray `(i, j)` of `sub`
/// that has a specular slot, in order.
fn slotted<'a>(
    sub: &'a crate::field::Subfield,
    slots: &'a Slots,
) -> impl Iterator<Item = (i32, i32, usize, u32)> + 'a {
    sub.rays().flat_map(move |(i, j, range)| {
        range.filter_map(move |t| {
            let slot = slots.get(t);
            (slot != NO_SLOT).then_some((i, j, t, slot))
        })
    })
}

/// Marks "no source" for a mirror slot.
const NO_SOURCE: u32 = u32::MAX;

/// Per subfield, per specular slot, the specular reflectance of the light
/// the slot carries, where a specular reflectance is textured (`ks` read at
/// the slot's point) or has a Fresnel coat (times its reflectance at the
/// angle the slot's direction makes with the normal); empty where neither is.
fn slot_ks_of(geo: &FieldGeometry, slots: &[Slots]) -> Vec<Vec<Half3>> {
    let varies = |prim: u32| {
        let object = geo.primitives[prim as usize].object;
        geo.textures.object(object).is_some_and(|o| o.ks.is_some())
            || geo.materials[object as usize].coat != Coat::None
    };
    if !(0..geo.primitives.len() as u32).any(varies) {
        return Vec::new();
    }
    (0..geo.subfields.len())
        .into_par_iter()
        .map(|k| {
            let sub = &geo.subfields[k];
            slotted(sub, &slots[k])
                .map(|(i, j, t, _)| {
                    let prim = sub.primitive(t);
                    let material = geo.material_at(prim, geo.tint_point(k, i, j, t));
                    if material.coat == Coat::None {
                        return Half3::new(material.ks);
                    }
                    let (_, n) = geo.surface_at(k, i, j, t);
                    let flipped = geo.primitives[prim as usize].flipped;
                    Half3::new(material.specular_on(geo.leaving(k, t).dot(n).abs(), flipped))
                })
                .collect()
        })
        .collect()
}

impl Statics {
    /// `ks` of specular slot `slot` (T-intersection `t`) of subfield `k`.
    #[inline(always)]
    fn ks(&self, geo: &FieldGeometry, k: usize, slot: usize, t: usize) -> Vec3 {
        match self.slot_ks.get(k) {
            Some(ks) => ks[slot].get(),
            None => geo.material_of(geo.subfields[k].prim(t)).ks,
        }
    }

    /// `kd / pi` of element `e`, whose primitive's shade is `shade`.
    #[inline(always)]
    fn kd_over_pi(&self, shade: &Shade, e: usize) -> Vec3 {
        match self.element_kd_over_pi.get(e) {
            Some(k) => *k,
            None => shade.kd_over_pi,
        }
    }

    /// Subfield and slot of global specular slot `g`.
    #[inline]
    fn locate(&self, g: u32) -> (usize, usize) {
        let k = self.spec_bases.partition_point(|&b| b <= g) - 1;
        (k, (g - self.spec_bases[k]) as usize)
    }
}

/// The unshot radiance leaving T-intersection `t` of subfield `k`.
#[inline(always)]
fn unshot_out(geo: &FieldGeometry, slots: &[Slots], unshot: &Unshot, k: usize, t: usize) -> Vec3 {
    unshot_out_but(geo, slots, unshot, k, t, &[])
}

/// [`unshot_out`] without the specular part where `no_specular` (by
/// primitive; empty for none) says so.
#[inline(always)]
fn unshot_out_but(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    k: usize,
    t: usize,
    no_specular: &[bool],
) -> Vec3 {
    let sub = &geo.subfields[k];
    let shade = &unshot.statics.shades[sub.primitive(t) as usize];
    let mut out = if unshot.emission {
        shade.emission
    } else {
        Vec3::ZERO
    };
    if shade.diffuse {
        let e = sub.element(t);
        if e != NO_ELEMENT {
            out += unshot.statics.kd_over_pi(shade, e as usize) * unshot.irradiance[e as usize];
        }
    }
    if shade.specular
        && !no_specular
            .get(sub.primitive(t) as usize)
            .is_some_and(|&no| no)
    {
        out += unshot.specular[k][slots[k].get(t) as usize].get();
    }
    out
}

/// Whether the partner `p` of `t` faces back towards `t` (light arrives at its front).
#[inline]
fn faces_back(sub: &crate::field::Subfield, t: usize, p: usize) -> bool {
    (sub.prim(t) & SAME) != (sub.prim(p) & SAME)
}

/// The radiance arriving at point `x` on primitive side `prim` travelling
/// against oriented direction `towards_source` (i.e. coming from there), read
/// from the nearest ray of that direction, less the specular light of the
/// primitives `no_specular` marks (by primitive; empty for none). `None` if
/// the field has no T-intersection of this surface there.
#[allow(clippy::too_many_arguments)]
#[inline]
fn arriving(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    o: Oriented,
    x: Vec3,
    prim: u32,
    tolerance: f32,
    no_specular: &[bool],
) -> Option<Vec3> {
    arriving_source(geo, o, x, prim, tolerance).map(|source| {
        source.map_or(Vec3::ZERO, |(k, p)| {
            unshot_out_but(geo, slots, unshot, k, p, no_specular)
        })
    })
}

/// Where the light of [`arriving`] comes from: `None` if the field has no
/// T-intersection of this surface there, `Some(None)` if nothing sends light
/// (it leaves the scene or meets a back face), else the subfield and index of
/// the T-intersection that sends it.
#[inline]
fn arriving_source(
    geo: &FieldGeometry,
    o: Oriented,
    x: Vec3,
    prim: u32,
    tolerance: f32,
) -> Option<Option<(usize, usize)>> {
    let k = o.index as usize;
    // One projection gives the nearest ray and the depth along it.
    let f = geo.grid.to_frame(geo.directions.get(k), x);
    let (i, j) = (
        crate::field::floor_i32(geo.grid.cell_coord(f.x)),
        crate::field::floor_i32(geo.grid.cell_coord(f.y)),
    );
    let sub = &geo.subfields[k];
    let range = sub.ray(i, j)?;
    let t = geo.tint_at_depth(sub, range.clone(), f.z, prim, tolerance)?;
    // The surface must send light towards the source, i.e. along `o`.
    if sub.along_w(t) == o.flipped {
        return None;
    }
    Some(match sub.partner(t, &range) {
        Some(p) if faces_back(sub, t, p) && sends_along_ray(geo, k, (i, j), p) => Some((k, p)),
        _ => None,
    })
}

/// Whether T-intersection `t` of ray `cell` in subfield `k` sends light the
/// way it leaves along that ray: as in Mitsuba, a smooth mesh's triangle
/// sends nothing towards directions below its shading normal's hemisphere,
/// though they lie above its face (a box of shared vertices near its edges).
#[inline]
fn sends_along_ray(geo: &FieldGeometry, k: usize, cell: (i32, i32), t: usize) -> bool {
    let prim = &geo.primitives[geo.subfields[k].primitive(t) as usize];
    if !matches!(
        prim.kind,
        crate::field::primitive::PrimKind::Triangle { .. }
    ) {
        return true;
    }
    let x = geo.tint_point(k, cell.0, cell.1, t);
    prim.shading_normal(x).dot(geo.leaving(k, t)) > 0.0
}

#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
fn gather_smooth(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    rays: &dyn SceneRays,
    next: NextCycle,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Unshot {
    let cycle = next.number;
    let elements = &geo.elements;
    let count = elements.len();
    let first = unshot.emission;
    let sampled = first && params.direct == DirectLighting::Sampled;
    // In the sampled first bounce the only unshot light is the emission, which
    // the diffuse receivers see through the emitter samples instead; the field
    // still carries it for the specular pull.
    let gather_field = !sampled;
    // Light that has already bounced twice is smooth: from the third gather
    // on, every `stride`-th direction is read and the rest are filled with
    // their mean (the normalisation below), a quarter of the work; from the
    // fifth (under a tenth of the emitted power left) every second of those.
    // The subset read turns with the cycle, so successive cycles read
    // different directions and their errors average out instead of adding.
    let stride = match (params.transport, cycle) {
        (Transport::Smooth, 3 | 4) => params.late_stride.max(1),
        (Transport::Smooth, 5..) => 2 * params.late_stride.max(1),
        _ => 1,
    };
    let phase = cycle as usize % stride;
    let receives: Vec<bool> = (0..count)
        .map(|e| geo.material_of(elements.prim[e]).kd != Vec3::ZERO)
        .collect();
    // Each element's face normal, where its shading normal differs.
    let faces: Vec<Option<Vec3>> = (0..count)
        .map(|e| {
            let face = geo.normal_at(elements.prim[e], elements.position[e]);
            (face != elements.normal[e]).then_some(face)
        })
        .collect();
    // The emission's first reflection in flat mirrors is an image of each
    // emitter behind the mirror: small facets show it through a few
    // direction cells each, a lattice of bright patches on the receivers
    // (one per cell), so it is sampled as direct light instead.
    let flat_mirrors: Vec<bool> = if unshot.mirrored_emission {
        sampled_flat_mirrors(geo, MIRROR_PAIRS)
    } else {
        Vec::new()
    };
    // Curved mirrors show an emitter through a few direction cells, which
    // the elements' one line per direction turns into a lattice of dots:
    // their light is traced from the emitters instead (caustics), as is
    // the light glass passes (the field leaves the emission at glass out).
    let curved_mirrors: Vec<bool> = if unshot.mirrored_emission {
        caustics::casters(geo, |p| is_flat_mirror(geo, p))
    } else {
        Vec::new()
    };
    let no_specular: Vec<bool> = flat_mirrors
        .iter()
        .zip(&curved_mirrors)
        .map(|(&f, &c)| f || c)
        .collect();
    let mut irradiance = if gather_field {
        let reads = GatherReads {
            receives: &receives,
            faces: &faces,
            no_specular: &no_specular,
            stride,
            phase,
        };
        gather_through_field(geo, slots, unshot, reads, progress, share)
    } else {
        progress(CHUNKS as u64);
        vec![Vec3::ZERO; count]
    };
    let delivered = add_first_bounce(
        geo,
        params,
        rays,
        share,
        unshot,
        (&flat_mirrors, &curved_mirrors),
        &mut irradiance,
    );
    let specular = specular_pull(
        geo,
        params,
        slots,
        unshot,
        sampled.then_some(rays),
        next.spare,
        progress,
        share,
    );
    Unshot {
        irradiance,
        specular,
        emission: false,
        mirrored_emission: sampled,
        delivered,
        statics: unshot.statics.clone(),
    }
}

/// Adds to `irradiance` (per element) what a gather takes by sampling
/// rather than through the field: in the first bounce, the emitting
/// surfaces' direct light (when sampled) and the lights that are no
/// surface; after it, the emitters' images in the flat mirrors and the
/// caustics of the curved ones (`mirrors`, by primitive, empty for none).
/// The power the lights that are no surface delivered.
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
fn add_first_bounce(
    geo: &FieldGeometry,
    params: &PropagationParams,
    rays: &dyn SceneRays,
    share: &dyn Share,
    unshot: &Unshot,
    (flat_mirrors, curved_mirrors): (&[bool], &[bool]),
    irradiance: &mut [Vec3],
) -> Vec3 {
    let first = unshot.emission;
    if first && params.direct == DirectLighting::Sampled {
        let bounce = FirstBounce {
            surfaces: true,
            lights: false,
        };
        let direct = sampled_direct_shared(geo, params.direct_samples, rays, share, bounce);
        for (e, d) in irradiance.iter_mut().zip(direct) {
            *e += d;
        }
    }
    // The lights that are no surface reach the receivers only by sampling,
    // whatever the first bounce of the emitting surfaces.
    let delivered = if first {
        lights_direct(geo, params, rays, share, &unshot.statics, irradiance)
    } else {
        Vec3::ZERO
    };
    if flat_mirrors.iter().any(|&m| m) {
        let mirrored = sampled_mirrored(geo, mirror_samples(params), rays, flat_mirrors);
        for (e, d) in irradiance.iter_mut().zip(mirrored) {
            *e += d;
        }
    }
    if curved_mirrors.iter().any(|&m| m) {
        let caustic = caustics::caustic_irradiance(geo, rays, curved_mirrors);
        for (e, d) in irradiance.iter_mut().zip(caustic) {
            *e += d;
        }
    }
    delivered
}

/// What a cycle's gather through the field reads besides the field: per
/// element whether it receives light and its face normal where its shading
/// normal differs, the primitives whose specular light is left out (by
/// primitive), and the directions read (every `stride`-th from `phase`).
struct GatherReads<'a> {
    receives: &'a [bool],
    faces: &'a [Option<Vec3>],
    no_specular: &'a [bool],
    stride: usize,
    phase: usize,
}

/// The irradiance each element gathers of the unshot light arriving along
/// the field's rays of every direction `reads` names, its chunks of
/// directions shared between the processes of `share`; directions not read
/// (the stride) or whose ray misses the element's surface near it are
/// filled with the mean of the others.
fn gather_through_field(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: GatherReads,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Vec<Vec3> {
    let count = geo.elements.len();
    let k_count = geo.directions.len();
    let chunk_len = k_count.div_ceil(CHUNKS);
    // Each chunk is gathered by one process, all of it, so its sums are
    // the one-process sums; the directions it reads are its work.
    let chunk_reads: Vec<u64> = (0..CHUNKS)
        .map(|c| {
            ((c * chunk_len)..((c + 1) * chunk_len).min(k_count))
                .filter(|k| k % reads.stride == reads.phase)
                .count() as u64
        })
        .collect();
    let chunk_owner = share::split_by_weight(&chunk_reads, share.ranks());
    let rank = share.rank();
    let partial: Vec<(Vec<Vec3>, Vec<f32>)> = (0..CHUNKS)
        .into_par_iter()
        .map(|c| {
            if chunk_owner[c] != rank {
                progress(1);
                return (Vec::new(), Vec::new());
            }
            let directions = (c * chunk_len)..((c + 1) * chunk_len).min(k_count);
            let sums = gather_chunk(geo, slots, unshot, &reads, directions);
            progress(1);
            sums
        })
        .collect();
    let partial = complete_chunks(share, partial, count, &chunk_owner);
    let mut e_sum = vec![Vec3::ZERO; count];
    let mut found = vec![0.0f32; count];
    for (es, fs) in &partial {
        for e in 0..count {
            e_sum[e] += es[e];
            found[e] += fs[e];
        }
    }
    // Directions not read (the stride) or whose ray misses this surface
    // near the point (edges, grazing) are filled with the mean of the others.
    let hemisphere = &unshot.statics.hemisphere;
    (0..count)
        .map(|e| {
            if found[e] > 0.0 {
                e_sum[e] * (hemisphere[e] / found[e])
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

/// One chunk of [`gather_through_field`]: per element, the weighted sum of
/// the light arriving along `directions` and the weight found.
fn gather_chunk(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    reads: &GatherReads,
    directions: std::ops::Range<usize>,
) -> (Vec<Vec3>, Vec<f32>) {
    let elements = &geo.elements;
    let count = elements.len();
    let h = geo.grid.h;
    let mut e_sum = vec![Vec3::ZERO; count];
    let mut found = vec![0.0f32; count];
    for k in directions {
        if k % reads.stride != reads.phase {
            continue;
        }
        let dir = geo.directions.get(k);
        for e in 0..count {
            if !reads.receives[e] {
                continue;
            }
            let cos = elements.normal[e].dot(dir.w);
            if cos.abs() < 0.02 {
                continue;
            }
            let weight = cos.abs() * dir.weight;
            // Light arrives from the side the normal faces; as in
            // Mitsuba, none from below the face, though the shading
            // normal's hemisphere takes in that direction (a smooth
            // mesh's face would have to let it through).
            if reads.faces[e].is_some_and(|face| face.dot(dir.w) * cos <= 0.0) {
                found[e] += weight;
                continue;
            }
            let o = Oriented {
                index: k as u32,
                flipped: cos < 0.0,
            };
            let tol = depth_tolerance(h, cos);
            if let Some(l) = arriving(
                geo,
                slots,
                unshot,
                o,
                elements.position[e],
                elements.prim[e],
                tol,
                reads.no_specular,
            ) {
                e_sum[e] += l * weight;
                found[e] += weight;
            }
        }
    }
    (e_sum, found)
}

/// Specular (and glossy) pull: every specular T-intersection copies `ks`
/// times the radiance arriving from its mirrored direction(s).
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
fn specular_pull(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    sampled_emission: Option<&dyn SceneRays>,
    mut out_all: Vec<Vec<Half3>>,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Vec<Vec<Half3>> {
    out_all.resize_with(geo.subfields.len(), Vec::new);
    let lens: Vec<usize> = unshot.specular.iter().map(Vec::len).collect();
    let owner = pull_owners(params, unshot, share);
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
    share::complete(share, &mut out_all, &lens, &owner);
    out_all
}

/// Which process pulls each subfield (empty for one process): its work is
/// about its slots (a glossy slot reads a lobe of directions).
fn pull_owners(params: &PropagationParams, unshot: &Unshot, share: &dyn Share) -> Vec<usize> {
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
struct EmitterBounds(Vec<(Vec3, f32)>);

impl EmitterBounds {
    fn of(geo: &FieldGeometry) -> Self {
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
    fn may_see(&self, x: Vec3, r: Vec3, cone: f32) -> bool {
        self.0.iter().any(|&(c, rad)| {
            let v = c - x;
            let dist = v.length();
            dist <= rad || v.dot(r) / dist >= (cone + (rad / dist).asin()).min(PI).cos()
        })
    }
}

/// One cycle's specular pull: what each slot reads.
struct Pull<'a> {
    geo: &'a FieldGeometry,
    params: &'a PropagationParams,
    slots: &'a [Slots],
    unshot: &'a Unshot,
    /// The scene, in the first bounce of the sampled emission.
    sampled_emission: Option<&'a dyn SceneRays>,
    emitters: EmitterBounds,
}

impl Pull<'_> {
    /// The new specular radiance of every slot of subfield `k` into `out`.
    fn subfield(&self, k: usize, out: &mut [Half3]) {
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
            out[slot as usize] = Half3::new(self.slot_light(k, (i, j, t), slot as usize, cone));
        }
    }

    /// The light leaving T-intersection `t` of ray `(i, j)` of subfield
    /// `k` (specular slot `slot`, direction cell of half-angle `cone`) that
    /// is found by looking it up: a glossy lobe's, a mirror's in the first
    /// bounce, glass's both ways.
    fn slot_light(&self, k: usize, (i, j, t): (i32, i32, usize), slot: usize, cone: f32) -> Vec3 {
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
            let seed = hash(k as u32 ^ hash(t as u32));
            let sum = glossy_directions(n, leaving, material.glossiness, count, seed)
                .filter_map(lookup)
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
    fn arriving_at(&self, at: &Arrival, r: Vec3, n: Vec3, prim_id: u32) -> Option<Vec3> {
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

/// Where a pulled slot reads its light: T-intersection `t` of subfield
/// `k`, at `x`, its direction cell's half-angle `cone`, and whether it is
/// glossy (a lobe's sample reads one ray, not a cone).
struct Arrival {
    k: usize,
    t: usize,
    x: Vec3,
    cone: f32,
    glossy: bool,
}

/// The mean emission seen from `origin` over the cone of half-angle `cone`
/// about `r` ([`CONE_SAMPLES`] rays; those below the surface of normal `n`
/// count as dark).
fn emission_in_cone(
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

/// The gather's per-chunk sums, each computed by its owner, completed on
/// every process (one process: as they are).
fn complete_chunks(
    share: &dyn Share,
    partial: Vec<(Vec<Vec3>, Vec<f32>)>,
    count: usize,
    owner: &[usize],
) -> Vec<(Vec<Vec3>, Vec<f32>)> {
    if share.ranks() <= 1 {
        return partial;
    }
    let (mut sums, mut found): (Vec<Vec<[f32; 3]>>, Vec<Vec<f32>>) = partial
        .into_iter()
        .map(|(s, f)| (s.into_iter().map(<[f32; 3]>::from).collect(), f))
        .unzip();
    let lens = vec![count; owner.len()];
    share::complete(share, &mut sums, &lens, owner);
    share::complete(share, &mut found, &lens, owner);
    sums.into_iter()
        .zip(found)
        .map(|(s, f)| (s.into_iter().map(Vec3::from_array).collect(), f))
        .collect()
}

/// [`sampled_direct`] with the elements split between the processes of
/// `share` (each element's value is independent of the others).
fn sampled_direct_shared(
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

/// The paper's push, one cycle: sequential so that scattered deposits are
/// deterministic.
#[allow(clippy::too_many_arguments)] // the cycle's inputs and the processes sharing it
fn push_paper(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    rays: &dyn SceneRays,
    cycle: u32,
    progress: &(dyn Fn(u64) + Sync),
    share: &dyn Share,
) -> Unshot {
    let elements = &geo.elements;
    let mut accumulator: Vec<(Vec3, u32)> = vec![(Vec3::ZERO, u32::MAX); elements.len()];
    let mut specular: Vec<Vec<Vec3>> = unshot
        .specular
        .iter()
        .map(|s| vec![Vec3::ZERO; s.len()])
        .collect();
    let element_cos: Vec<f32> = (0..elements.len())
        .map(|e| {
            elements.normal[e]
                .dot(geo.directions.get(elements.subfield[e] as usize).w)
                .abs()
                .max(1e-3)
        })
        .collect();
    // Progressive refinement shoots in descending order of unshot power; here
    // every deposit goes to the next cycle, so the order fixes only the
    // order of summation: one pass over the T-intersections (in subfield,
    // ray and depth order) does the shooting of every object at once. The
    // deposits of a batch of subfields are found in parallel and added in
    // that order, so the sums are the same whatever the thread count.
    progress(CHUNKS as u64);
    let subfields: Vec<usize> = (0..geo.subfields.len()).collect();
    // Between processes, the subfields of each batch are dealt out in turn
    // and every process adds every batch's deposits in the same order.
    let (rank, ranks) = (share.rank(), share.ranks());
    for batch in subfields.chunks(PAPER_BATCH) {
        let mut deposits: Vec<Vec<PaperDeposit>> = batch
            .par_iter()
            .map(|&k| {
                if k % ranks != rank {
                    progress(1);
                    return Vec::new();
                }
                let list = paper_deposits(geo, params, slots, unshot, k, &element_cos);
                progress(1);
                list
            })
            .collect();
        if ranks > 1 {
            complete_deposits(share, batch, &mut deposits);
        }
        for deposit in deposits.into_iter().flatten() {
            match deposit {
                PaperDeposit::Diffuse { element, power } => {
                    let acc = &mut accumulator[element as usize];
                    if acc.1 != cycle {
                        *acc = (Vec3::ZERO, cycle); // the cycle-number trick
                    }
                    acc.0 += power;
                }
                PaperDeposit::Specular {
                    subfield,
                    slot,
                    radiance,
                } => specular[subfield as usize][slot as usize] += radiance,
            }
        }
    }
    let mut irradiance: Vec<Vec3> = accumulator
        .into_iter()
        .map(|(e, c)| if c == cycle { e } else { Vec3::ZERO })
        .collect();
    // The paper has only emitting surfaces; lights that are no surface are
    // sampled for the first bounce as in the smooth transport.
    let delivered = if unshot.emission {
        lights_direct(geo, params, rays, share, &unshot.statics, &mut irradiance)
    } else {
        Vec3::ZERO
    };
    Unshot {
        irradiance,
        specular: specular
            .into_iter()
            .map(|v| v.into_iter().map(Half3::new).collect())
            .collect(),
        emission: false,
        mirrored_emission: false,
        delivered,
        statics: unshot.statics.clone(),
    }
}

/// Fills the deposit lists of `batch`'s subfields that other processes of
/// `share` found (subfield `k` is process `k % ranks`'s).
fn complete_deposits(share: &dyn Share, batch: &[usize], deposits: &mut [Vec<PaperDeposit>]) {
    let (rank, ranks) = (share.rank(), share.ranks());
    // Per list: its length, then 6 words per deposit (kind, index, slot, RGB).
    let mut mine: Vec<u32> = Vec::new();
    for (&k, list) in batch.iter().zip(deposits.iter()) {
        if k % ranks != rank {
            continue;
        }
        mine.push(list.len() as u32);
        for d in list {
            let (kind, index, slot, v) = match *d {
                PaperDeposit::Diffuse { element, power } => (0, element, 0, power),
                PaperDeposit::Specular {
                    subfield,
                    slot,
                    radiance,
                } => (1, subfield, slot, radiance),
            };
            mine.extend([
                kind,
                index,
                slot,
                v.x.to_bits(),
                v.y.to_bits(),
                v.z.to_bits(),
            ]);
        }
    }
    let words: Vec<Vec<u32>> = share
        .all_gather(bytemuck::cast_slice(&mine))
        .iter()
        .map(|bytes| {
            bytes
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        })
        .collect();
    let mut at = vec![0usize; ranks];
    for (&k, list) in batch.iter().zip(deposits.iter_mut()) {
        let o = k % ranks;
        if o == rank || o >= words.len() {
            continue;
        }
        let words = &words[o];
        let count = words.get(at[o]).copied().unwrap_or(0) as usize;
        at[o] += 1;
        let records = words.get(at[o]..at[o] + 6 * count).unwrap_or(&[]);
        at[o] += 6 * count;
        list.clear();
        list.extend(records.chunks_exact(6).map(|w| {
            let v = Vec3::new(
                f32::from_bits(w[3]),
                f32::from_bits(w[4]),
                f32::from_bits(w[5]),
            );
            if w[0] == 0 {
                PaperDeposit::Diffuse {
                    element: w[1],
                    power: v,
                }
            } else {
                PaperDeposit::Specular {
                    subfield: w[1],
                    slot: w[2],
                    radiance: v,
                }
            }
        }));
    }
}

/// Subfields whose paper-push deposits are found at once (in parallel)
/// before being added in order: enough for the threads, few enough that
/// the batch's deposit lists stay small (a few MiB each at n = 300).
const PAPER_BATCH: usize = 16;

/// What the paper's push adds to the next cycle from one lit segment.
enum PaperDeposit {
    /// Power into a diffuse element's accumulator.
    Diffuse { element: u32, power: Vec3 },
    /// Radiance into a specular slot of a subfield.
    Specular {
        subfield: u32,
        slot: u32,
        radiance: Vec3,
    },
}

/// The paper push's deposits from the T-intersections of subfield `k`, in
/// ray and depth order: each lit segment's unshot light into the element
/// nearest the receiver's normal and, off a specular receiver, into the ray
/// nearest the reflected direction (or a glossy cone's).
fn paper_deposits(
    geo: &FieldGeometry,
    params: &PropagationParams,
    slots: &[Slots],
    unshot: &Unshot,
    k: usize,
    element_cos: &[f32],
) -> Vec<PaperDeposit> {
    let sub = &geo.subfields[k];
    let dir = geo.directions.get(k);
    let mut out = Vec::new();
    for (i, j, range) in sub.rays() {
        for s in range.clone() {
            let Some(r) = sub.partner(s, &range) else {
                continue;
            };
            if !faces_back(sub, s, r) {
                continue; // hits a back face: absorbed
            }
            let l = unshot_out(geo, slots, unshot, k, s);
            if l == Vec3::ZERO {
                continue;
            }
            let material = geo.material_of(sub.prim(r));
            // Diffuse: into the accumulator nearest the normal.
            let e = sub.element(r);
            if material.kd != Vec3::ZERO && e != NO_ELEMENT {
                out.push(PaperDeposit::Diffuse {
                    element: e,
                    power: l * (dir.weight * element_cos[e as usize]),
                });
            }
            // Specular: into the ray nearest the reflected direction (or a cone).
            if material.is_specular() {
                let prim_id = sub.primitive(r);
                let (x, n) = geo.surface_at(k, i, j, r);
                let back = -geo.leaving(k, s);
                // The coat's reflectance at the angle of arrival (the
                // reflected direction makes the same angle).
                let flipped = geo.primitives[prim_id as usize].flipped;
                let ks = geo
                    .material_at(prim_id, x)
                    .specular_on(back.dot(n).abs(), flipped);
                let mut deposit = |out_dir: Vec3, share: Vec3, prim_id: u32| {
                    let o = geo.directions.nearest(out_dir);
                    let k2 = o.index as usize;
                    let (i2, j2) = geo.nearest_cell(k2, x);
                    let tol = depth_tolerance(geo.grid.h, out_dir.dot(n));
                    if let Some(t2) = geo.tint_near(k2, i2, j2, x, prim_id, tol) {
                        let sub2 = &geo.subfields[k2];
                        let along_plus = !o.flipped;
                        if sub2.along_w(t2) == along_plus {
                            let dw2 = geo.directions.get(k2).weight;
                            // Power-preserving: L' dw' = ks L dw.
                            out.push(PaperDeposit::Specular {
                                subfield: k2 as u32,
                                slot: slots[k2].get(t2),
                                radiance: share * l * (dir.weight / dw2),
                            });
                        }
                    }
                };
                if material.is_glossy() {
                    let count = params.glossy_samples.max(1);
                    let seed = hash(k as u32 ^ hash(r as u32));
                    for d in glossy_directions(n, back, material.glossiness, count, seed) {
                        deposit(d, ks / count as f32, prim_id);
                    }
                } else {
                    deposit(2.0 * back.dot(n) * n - back, ks, prim_id);
                }
                // Glass passes the rest on into the ray of its refracted
                // direction at the other side of its surface (its twin);
                // the radiance grows by the index ratio squared going in.
                let twin = geo.twins[prim_id as usize];
                if let (Some(glass), true) =
                    (material.glass(), twin != crate::field::primitive::NO_TWIN)
                {
                    if let Some((far, factor)) = glass.transmitted(back, n, flipped) {
                        // `factor` is the gathering direction's (over the
                        // gain); pushed, the light gains it going in.
                        let gain = glass.radiance_gain(flipped);
                        deposit(far, factor * (gain * gain), twin);
                    }
                }
            }
        }
    }
    out
}

/// Which lights a sampled first bounce takes.
#[derive(Debug, Clone, Copy)]
struct FirstBounce {
    /// The emitting surfaces.
    surfaces: bool,
    /// The lights that are no surface ([`FieldGeometry::lights`]).
    lights: bool,
}

/// The power the irradiance `direct` (per element) brings to the
/// elements: each one's irradiance times its area as the field carries its
/// light (its étendue over its hemisphere), as the books count what the
/// receivers absorb.
fn delivered_power(statics: &Statics, direct: &[Vec3]) -> Vec3 {
    direct
        .iter()
        .enumerate()
        .filter(|&(e, _)| statics.hemisphere[e] > 0.0)
        .map(|(e, &d)| d * (statics.element_etendue[e].0 / statics.hemisphere[e]))
        .sum()
}

/// Adds to `irradiance` (per element) what the lights that are no surface
/// bring straight to each element; the power they brought.
fn lights_direct(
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
fn sampled_direct_in(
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
fn mirror_samples(params: &PropagationParams) -> u32 {
    params.direct_samples.div_ceil(4).max(4)
}

/// Whether primitive `p` is an ideal mirror whose reflection is one plane's:
/// a rectangle or a triangle shaded with its own normal.
fn is_flat_mirror(geo: &FieldGeometry, p: usize) -> bool {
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
const MIRROR_PAIRS: usize = 50_000_000;

/// The flat mirrors whose emitter images [`sampled_mirrored`] samples (by
/// primitive): all of them, or where elements times mirrors would pass
/// [`MIRROR_PAIRS`], the largest that fit (the rest keep the field's light,
/// as curved mirrors do).
fn sampled_flat_mirrors(geo: &FieldGeometry, pairs: usize) -> Vec<bool> {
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
fn reflect_point(p: Vec3, plane: glam::Vec4) -> Vec3 {
    p - 2.0 * (plane.truncate().dot(p) - plane.w) * plane.truncate()
}

/// The image of emitter `prim` in the mirror plane `plane`, facing as the
/// emitter's reflection faces (a reflection turns a surface's handedness,
/// so two edges or corners swap).
fn mirrored_emitter(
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
fn within_flat(prim: &crate::field::primitive::Primitive, q: Vec3, margin: f32) -> bool {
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
    let emitters: Vec<(usize, Vec3, f32)> = (0..geo.primitives.len())
        .filter(|&p| geo.material_of(p as u32).is_emitter())
        .map(|p| {
            let (c, r) = bounding_sphere(&geo.primitives[p]);
            (p, c, r)
        })
        .collect();
    let mirrors: Vec<usize> = (0..geo.primitives.len())
        .filter(|&p| flat_mirrors.get(p).is_some_and(|&m| m))
        .collect();
    let elements = &geo.elements;
    let samples = samples.max(1);
    let eps = crate::tolerance::surface_offset(geo.grid.radius);
    (0..elements.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|e| {
            if emitters.is_empty() || geo.material_of(elements.prim[e]).kd == Vec3::ZERO {
                return Vec3::ZERO;
            }
            let x = elements.position[e];
            let n = elements.normal[e];
            let ng = geo.normal_at(elements.prim[e], x);
            let origin = x + ng * eps;
            let mut total = Vec3::ZERO;
            for &f in &mirrors {
                if f as u32 == elements.prim[e] {
                    continue;
                }
                let plane = geo.planes[f];
                let nf = plane.truncate();
                let above = nf.dot(origin) - plane.w;
                if above <= 0.0 {
                    continue; // behind the mirror
                }
                let mirror = &geo.primitives[f];
                // A textured mirror's ks is read where each sample meets it.
                let textured = geo
                    .textures
                    .object(mirror.object)
                    .is_some_and(|o| o.ks.is_some());
                let coated = geo.material_of(f as u32).coat != Coat::None;
                let ks = match textured || coated {
                    true => Vec3::ONE,
                    false => geo.material_of(f as u32).ks,
                };
                for &(p, c, r) in &emitters {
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
                    let virtual_emitter = mirrored_emitter(&geo.primitives[p], plane);
                    let le = geo.materials[geo.primitives[p].object as usize].emission;
                    let seed = hash(e as u32 ^ hash((f * 7919 + p) as u32 + 1));
                    let mut sum = Vec3::ZERO;
                    for i in 0..samples {
                        let (u, v) = sample_2d(i, samples, seed);
                        let Some((dir, dist, weight)) =
                            sample_emitter(&virtual_emitter, origin, u, v)
                        else {
                            continue;
                        };
                        let towards = -nf.dot(dir);
                        let cos = n.dot(dir);
                        if cos <= 0.0 || ng.dot(dir) <= 0.0 || towards <= 0.0 {
                            continue;
                        }
                        // Where the ray meets the mirror, and what is left
                        // of the path to the emitter after the bounce.
                        let to_mirror = above / towards;
                        let q = origin + dir * to_mirror;
                        let beyond = dist - to_mirror;
                        if beyond <= eps || !within_flat(mirror, q, 0.0) {
                            continue;
                        }
                        let bounced = dir + 2.0 * towards * nf;
                        if !rays.occluded(origin, dir, to_mirror - eps)
                            && !rays.occluded(
                                q + nf * eps,
                                bounced,
                                crate::tolerance::short_of_light(beyond) - eps,
                            )
                        {
                            let tint = match textured || coated {
                                true => geo.material_at(f as u32, q).specular_at(towards),
                                false => Vec3::ONE,
                            };
                            sum += tint * (cos * weight);
                        }
                    }
                    total += ks * le * (sum / samples as f32);
                }
            }
            total
        })
        .collect()
}

/// A sphere holding primitive `prim`.
fn bounding_sphere(prim: &crate::field::primitive::Primitive) -> (Vec3, f32) {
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

fn planar_sample(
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

    /// A small sphere light seen in a flat mirror lights the floor as its
    /// image would: `ks pi L (r/d)^2 cos` (the irradiance of a sphere of
    /// radiance `L` and radius `r` at distance `d`, angle `cos` to the
    /// normal); where the line to the image passes beside the mirror, not at all.
    #[test]
    fn an_emitter_seen_in_a_flat_mirror_lights_as_its_image() {
        use crate::scene::{Material, Object, Scene, Shape};
        let object = |shape, material| Object {
            name: "o".into(),
            shape,
            material,
            two_sided: false,
        };
        let (center, radius, radiance) = (Vec3::new(0.5, 0.5, 0.0), 0.05, 10.0);
        let scene = Scene::new(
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
        .unwrap();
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
