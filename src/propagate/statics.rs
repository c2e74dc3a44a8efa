//! What does not change from cycle to cycle, resolved once before the
//! first: each T-intersection's shade, each specular slot's sources (the
//! slot its mirrored ray reads, glass's two), étendues and emission.

use super::gather::arriving_source;
use super::packed::Packed;
use super::{exact, Shade, Share, Unshot, NO_SLOT};
use crate::field::directions::Oriented;
use crate::field::specular::{Half3, Slots};
use crate::field::{FieldGeometry, NO_ELEMENT};
use crate::scene::Coat;
use crate::tolerance::depth_tolerance;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

/// What never changes between cycles: per-primitive shading, the étendue
/// (`sum h^2 dw`) each element's outgoing radiance is carried on, the slots
/// whose light leaves the scene, and each mirror T-intersection's source.
pub(super) struct Statics {
    pub(super) shades: Vec<Shade>,
    /// Per element: étendue of the T-intersections linked to it, and of those that escape.
    pub(super) element_etendue: Vec<(f32, f32)>,
    /// Per subfield: specular slots whose light leaves the scene.
    pub(super) slot_escapes: Vec<Vec<u32>>,
    /// Emitted power and the part of it that escapes at once.
    pub(super) emitted: (Vec3, Vec3),
    /// Per subfield, per specular slot: for an ideal mirror, the element of
    /// the source of the light arriving from the mirrored direction (its
    /// diffuse part), resolved once; [`NO_SOURCE`] for none or a glossy slot.
    pub(super) mirror: Vec<Vec<u32>>,
    /// Per subfield, ascending by slot: the mirror slots whose source is
    /// itself specular, with the source's global specular slot (few: only
    /// where one specular object sees another).
    pub(super) mirror_specular: Vec<Vec<(u32, u32)>>,
    /// Per subfield: whether any specular slot is glossy or glass (else
    /// all are ideal mirrors, whose sources are resolved once).
    pub(super) glossy_slots: Vec<bool>,
    /// Per subfield, per glass slot in slot order: its two sources,
    /// resolved once (empty without glass).
    pub(super) glass: Vec<Vec<GlassSources>>,
    /// Global index of each subfield's first specular slot.
    pub(super) spec_bases: Vec<u32>,
    /// In a partitioned build, per subfield: the source element of each
    /// glossy lobe sample that falls in another process's subfield, in
    /// slot and sample order (see [`Sources::glossy`]), packed.
    pub(super) glossy: Vec<Packed>,
    /// Per subfield, ascending by index into `glossy`: the samples whose
    /// source is specular, with its global specular slot.
    pub(super) glossy_specular: Vec<Vec<(u32, u32)>>,
    /// The global specular slots in other processes' subfields that this
    /// process's sources read, ascending: their unshot radiance is sent to
    /// it each cycle by their holders (empty without a partition).
    pub(super) remote: Vec<u32>,
    /// Per process: the global specular slots of this process's subfields
    /// that it reads ([`Self::remote`] there, in its order), whose unshot
    /// radiance this process sends it each cycle.
    pub(super) serve: Vec<Vec<u32>>,
    /// Per element: `sum_k |n . w_k| dw_k` over all directions (about pi).
    pub(super) hemisphere: Vec<f32>,
    /// Per element of a textured field: its albedo over pi (its footprint's
    /// mean); empty without textures, when each primitive's shade has it.
    pub(super) element_kd_over_pi: Vec<Vec3>,
    /// Per subfield, per specular slot of a field with a textured specular
    /// reflectance: `ks` read at the slot's point; empty otherwise, when
    /// each primitive's material has it.
    pub(super) slot_ks: Vec<Vec<Half3>>,
}

/// Every subfield's [`Sources`], all resolved once (in a partitioned
/// build, the sources in other processes' subfields asked of them, see
/// [`super::remote`]; `glossy_samples`: a glossy lobe's samples).
pub(super) fn slot_sources(
    geo: &FieldGeometry,
    shades: &[Shade],
    slots: &[Slots],
    spec_bases: &[u32],
    (share, glossy_samples): (&dyn Share, u32),
) -> Vec<Sources> {
    // The source of the light arriving along `o` at `x` (primitive side
    // `prim`, depth tolerance `tol`), resolved to what its light is made of.
    let answer = |o: Oriented, x: Vec3, prim: u32, tol: f32| {
        Source::of(
            geo,
            shades,
            slots,
            spec_bases,
            arriving_source(geo, o, x, prim, tol).flatten(),
        )
    };
    match geo.partition {
        None => (0..geo.subfields.len())
            .into_par_iter()
            .map(|k| {
                let look = |q: Asked| answer(q.o, q.x, q.prim, q.tol);
                subfield_sources(geo, slots, k, glossy_samples, &look)
            })
            .collect(),
        Some(_) => super::remote::sources_shared(geo, slots, share, glossy_samples, &answer),
    }
}

/// What a subfield's specular slots read, resolved once.
#[derive(Default)]
pub(super) struct Sources {
    /// Per slot: an ideal mirror's source element ([`NO_SOURCE`] for none,
    /// or a slot looked up each cycle).
    pub(super) mirror: Vec<u32>,
    /// Ascending by slot: the mirror slots whose source is specular, with
    /// the source's global specular slot.
    pub(super) mirror_specular: Vec<(u32, u32)>,
    /// Whether any slot is looked up each cycle (glossy or glass).
    pub(super) looked_up: bool,
    /// Per glass slot in slot order: its two sources.
    pub(super) glass: Vec<GlassSources>,
    /// In a partitioned build, per glossy lobe sample that falls in
    /// another process's subfield (in slot and sample order): its
    /// source's element (while its sources are found; then packed).
    pub(super) glossy: Vec<u32>,
    /// `glossy` packed, once every source is found ([`Self::finish`]).
    pub(super) glossy_packed: Packed,
    /// Ascending by index into `glossy`: the samples whose source is
    /// specular, with the source's global specular slot.
    pub(super) glossy_specular: Vec<(u32, u32)>,
}

/// A look-up of the source of the light arriving along `o` at `x` on
/// primitive side `prim` (depth tolerance `tol`), for `target`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Asked {
    pub(super) target: Target,
    pub(super) o: Oriented,
    pub(super) x: Vec3,
    pub(super) prim: u32,
    pub(super) tol: f32,
}

/// Which source of a subfield's [`Sources`] a look-up finds: an ideal
/// mirror slot's, glass slot `index`'s reflected or refracted one, or a
/// glossy lobe's sample in another process's subfield.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Target {
    /// The ideal mirror slot's.
    Mirror(u32),
    /// The glass slot's (its index among the subfield's glass slots) along its mirrored direction.
    Reflected(u32),
    /// The glass slot's along its refracted direction at its twin.
    Refracted(u32),
    /// The glossy lobe sample's (its index in [`Sources::glossy`]).
    Glossy(u32),
}

impl Sources {
    /// Puts `source`, found for `target`, in its place.
    pub(super) fn fill(&mut self, target: Target, source: Source) {
        match target {
            Target::Mirror(slot) => {
                self.mirror[slot as usize] = source.element;
                if source.specular != NO_SOURCE {
                    self.mirror_specular.push((slot, source.specular));
                }
            }
            Target::Reflected(i) => self.glass[i as usize].reflected = source,
            Target::Refracted(i) => self.glass[i as usize].refracted = source,
            Target::Glossy(i) => {
                self.glossy[i as usize] = source.element;
                if source.specular != NO_SOURCE {
                    self.glossy_specular.push((i, source.specular));
                }
            }
        }
    }

    /// Orders the sparse specular sources (found out of order when some
    /// were asked of other processes) and packs the glossy samples'.
    pub(super) fn finish(&mut self) {
        self.mirror_specular.sort_unstable_by_key(|&(slot, _)| slot);
        self.glossy_specular.sort_unstable_by_key(|&(i, _)| i);
        self.glossy_specular.shrink_to_fit();
        self.glossy_packed = Packed::of(&std::mem::take(&mut self.glossy));
    }
}

/// The [`Sources`] of subfield `k`, each source found by `look` (a glossy
/// lobe of `glossy_samples` samples: only its samples in other processes'
/// subfields, in a partitioned build; none for 0).
pub(super) fn subfield_sources(
    geo: &FieldGeometry,
    slots: &[Slots],
    k: usize,
    glossy_samples: u32,
    look: &dyn Fn(Asked) -> Source,
) -> Sources {
    let h = geo.grid.h;
    let sub = &geo.subfields[k];
    let mut out = Sources {
        mirror: Vec::with_capacity(slots[k].len()),
        ..Default::default()
    };
    for (i, j, t, slot) in slotted(sub, &slots[k]) {
        let prim_id = sub.primitive(t);
        let material = geo.material_of(prim_id);
        if material.is_glossy() || material.glass().is_some() {
            out.mirror.push(NO_SOURCE);
            out.looked_up = true;
            if material.glass().is_some() {
                let index = out.glass.len() as u32;
                out.glass
                    .push(GlassSources::of(geo, k, (i, j, t), index, look));
            } else if geo.partition.is_some() && glossy_samples > 0 {
                remote_lobe(geo, k, (i, j, t), glossy_samples, &mut out, look);
            }
            continue;
        }
        let (x, n) = geo.surface_at(k, i, j, t);
        let leaving = geo.leaving(k, t);
        let r = 2.0 * leaving.dot(n) * n - leaving;
        // Resolve the source to what its outgoing light is made of.
        let source = look(Asked {
            target: Target::Mirror(slot),
            o: geo.directions.nearest(r),
            x,
            prim: prim_id,
            tol: depth_tolerance(h, r.dot(n)),
        });
        out.mirror.push(NO_SOURCE);
        out.fill(Target::Mirror(slot), source);
    }
    out
}

/// The samples of the glossy lobe of T-intersection `t` of ray `(i, j)` of
/// subfield `k` that fall in other processes' subfields, each looked up by
/// `look` into `out` (the specular pull reads the rest itself each cycle).
fn remote_lobe(
    geo: &FieldGeometry,
    k: usize,
    (i, j, t): (i32, i32, usize),
    glossy_samples: u32,
    out: &mut Sources,
    look: &dyn Fn(Asked) -> Source,
) {
    let prim = geo.subfields[k].primitive(t);
    let glossiness = geo.material_of(prim).glossiness;
    let (x, n) = geo.surface_at(k, i, j, t);
    for r in super::specular::lobe_directions(geo, (k, t), n, glossiness, glossy_samples) {
        let o = geo.directions.nearest(r);
        if geo.holds(o.index as usize) {
            continue;
        }
        let index = out.glossy.len() as u32;
        out.glossy.push(NO_SOURCE);
        let source = look(Asked {
            target: Target::Glossy(index),
            o,
            x,
            prim,
            tol: depth_tolerance(geo.grid.h, r.dot(n)),
        });
        out.fill(Target::Glossy(index), source);
    }
}

/// Each element's étendue (of all its T-intersections, and of those whose
/// light leaves the scene) and the emitted power (all, and what escapes at
/// once), as exact sums ([`super::exact`]): the same whatever threads and
/// processes share the subfields (in a partitioned build each process sums
/// its own and the parts are added across them).
pub(super) fn etendue_and_emission(
    geo: &FieldGeometry,
    shades: &[Shade],
    share: &dyn Share,
) -> (Vec<(f32, f32)>, (Vec3, Vec3)) {
    let h2 = geo.grid.h * geo.grid.h;
    let count = geo.elements.len();
    let held: Vec<usize> = (0..geo.subfields.len())
        .filter(|&k| geo.partition.as_ref().is_none_or(|p| p.holds(k)))
        .collect();
    // Per element its two étendues, then the emitted power's and the
    // escaped emission's channels: one accumulator per thread's run of
    // subfields, added (exactly) after.
    let len = 2 * count + 6;
    let runs = rayon::current_num_threads().clamp(1, held.len().max(1));
    let sums = (0..runs)
        .into_par_iter()
        .map(|r| {
            let mut acc = vec![0i128; len];
            for &k in &held[super::share::range_of(held.len(), r, runs)] {
                add_etendue_and_emission(geo, shades, k, h2, &mut acc);
            }
            acc
        })
        .reduce(
            || vec![0i128; len],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                a
            },
        );
    let totals = if geo.partition.is_some() {
        exact::totals_across(share, &sums)
    } else {
        sums.iter().map(|&v| exact::to_f32(v)).collect()
    };
    let element_etendue = totals[..2 * count]
        .chunks_exact(2)
        .map(|c| (c[0], c[1]))
        .collect();
    let at = 2 * count;
    let emitted = (
        Vec3::from_slice(&totals[at..at + 3]),
        Vec3::from_slice(&totals[at + 3..at + 6]),
    );
    (element_etendue, emitted)
}

/// Subfield `k`'s part of [`etendue_and_emission`], added to `acc` (per
/// element its étendues, then six channels of emitted and escaped power).
fn add_etendue_and_emission(
    geo: &FieldGeometry,
    shades: &[Shade],
    k: usize,
    h2: f32,
    acc: &mut [i128],
) {
    let sub = &geo.subfields[k];
    let w = h2 * geo.directions.get(k).weight;
    let w_fixed = exact::to_fixed(w);
    let at = acc.len() - 6;
    for (_, _, range) in sub.rays() {
        for t in range.clone() {
            let gone = sub.partner(t, &range).is_none();
            let e = sub.element(t);
            if e != NO_ELEMENT {
                acc[2 * e as usize] += w_fixed;
                if gone {
                    acc[2 * e as usize + 1] += w_fixed;
                }
            }
            let le = shades[sub.primitive(t) as usize].emission;
            if le != Vec3::ZERO {
                let power = le * w;
                for (c, &p) in power.to_array().iter().enumerate() {
                    let p = exact::to_fixed(p);
                    acc[at + c] += p;
                    if gone {
                        acc[at + 3 + c] += p;
                    }
                }
            }
        }
    }
}

/// The statics of a propagation over `geo` with specular `slots`, by all
/// the processes of `share` together (each resolving its own subfields').
pub(super) fn statics_of(
    geo: &FieldGeometry,
    slots: &[Slots],
    share: &dyn Share,
    glossy_samples: u32,
) -> Statics {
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
    let (element_etendue, emitted) = etendue_and_emission(geo, &shades, share);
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
    for count in super::remote::slot_counts(geo, share, slots) {
        spec_bases.push(next);
        next += count;
    }
    let sources = slot_sources(geo, &shades, slots, &spec_bases, (share, glossy_samples));
    let (remote, serve) = exchanged_slots(geo, share, &spec_bases, &sources);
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
        spec_bases,
        remote,
        serve,
        ..Statics::of_sources(sources)
    }
}

/// The global specular slots in other processes' subfields whose unshot
/// radiance this process's mirror, glass and glossy sources read, and per
/// process those of this process's subfields it reads (see
/// [`super::remote::remote_slots`]; empty without a partition).
fn exchanged_slots(
    geo: &FieldGeometry,
    share: &dyn Share,
    spec_bases: &[u32],
    sources: &[Sources],
) -> (Vec<u32>, Vec<Vec<u32>>) {
    let read = sources.iter().flat_map(|s| {
        let glass = s
            .glass
            .iter()
            .flat_map(|g| [g.reflected.specular, g.refracted.specular])
            .filter(|&g| g != NO_SOURCE);
        let sparse = s.mirror_specular.iter().chain(&s.glossy_specular);
        sparse.map(|&(_, g)| g).chain(glass)
    });
    let (remote, serve) = super::remote::remote_slots(geo, share, spec_bases, read);
    if let Some(part) = &geo.partition {
        part.exchanged_slots
            .store(remote.len() as u64, std::sync::atomic::Ordering::Relaxed);
    }
    (remote, serve)
}

impl Statics {
    /// The statics' per-subfield tables of `sources`, the rest empty.
    fn of_sources(sources: Vec<Sources>) -> Statics {
        let mut st = Statics {
            shades: Vec::new(),
            element_etendue: Vec::new(),
            slot_escapes: Vec::new(),
            emitted: (Vec3::ZERO, Vec3::ZERO),
            mirror: Vec::with_capacity(sources.len()),
            mirror_specular: Vec::with_capacity(sources.len()),
            glossy_slots: Vec::with_capacity(sources.len()),
            glass: Vec::with_capacity(sources.len()),
            glossy: Vec::with_capacity(sources.len()),
            glossy_specular: Vec::with_capacity(sources.len()),
            spec_bases: Vec::new(),
            remote: Vec::new(),
            serve: Vec::new(),
            hemisphere: Vec::new(),
            element_kd_over_pi: Vec::new(),
            slot_ks: Vec::new(),
        };
        for s in sources {
            st.mirror.push(s.mirror);
            st.mirror_specular.push(s.mirror_specular);
            st.glossy_slots.push(s.looked_up);
            st.glass.push(s.glass);
            st.glossy.push(s.glossy_packed);
            st.glossy_specular.push(s.glossy_specular);
        }
        st
    }
}

/// What a slot's light arrives from, resolved to what that light is made
/// of: the source's element (its diffuse part) and its global specular
/// slot, each [`NO_SOURCE`] for none.
#[derive(Debug, Clone, Copy)]
pub(super) struct Source {
    pub(super) element: u32,
    pub(super) specular: u32,
}

impl Source {
    /// No source: nothing sends light.
    pub(super) const NONE: Source = Source {
        element: NO_SOURCE,
        specular: NO_SOURCE,
    };

    /// The source T-intersection `p` of subfield `k2` (`None`: nothing).
    pub(super) fn of(
        geo: &FieldGeometry,
        shades: &[Shade],
        slots: &[Slots],
        spec_bases: &[u32],
        source: Option<(usize, usize)>,
    ) -> Source {
        let mut out = Source::NONE;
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
    pub(super) fn unshot(&self, geo: &FieldGeometry, unshot: &Unshot) -> Vec3 {
        let st = &unshot.statics;
        let mut l = Vec3::ZERO;
        if self.element != NO_SOURCE {
            let shade = &st.shades[geo.elements.prim[self.element as usize] as usize];
            l += st.kd_over_pi(shade, self.element as usize)
                * unshot.irradiance[self.element as usize];
        }
        if self.specular != NO_SOURCE {
            l += unshot.specular_slot(geo, self.specular);
        }
        l
    }
}

/// A glass slot's sources, resolved once: along its mirrored direction and
/// along its refracted one at its twin, and the refracted light's factor
/// before `kt` (`(1 - F) / eta^2`, 0 under total internal reflection).
#[derive(Debug, Clone, Copy)]
pub(super) struct GlassSources {
    pub(super) reflected: Source,
    pub(super) refracted: Source,
    pub(super) through: f32,
}

impl GlassSources {
    /// The sources of glass T-intersection `t` of ray `(i, j)` of subfield
    /// `k` (its `index`-th glass slot), each found by `look`.
    pub(super) fn of(
        geo: &FieldGeometry,
        k: usize,
        (i, j, t): (i32, i32, usize),
        index: u32,
        look: &dyn Fn(Asked) -> Source,
    ) -> GlassSources {
        let prim_id = geo.subfields[k].primitive(t);
        let (x, n) = geo.surface_at(k, i, j, t);
        let leaving = geo.leaving(k, t);
        let source_along = |r: Vec3, n: Vec3, prim: u32, target: Target| {
            look(Asked {
                target,
                o: geo.directions.nearest(r),
                x,
                prim,
                tol: depth_tolerance(geo.grid.h, r.dot(n)),
            })
        };
        let reflected = source_along(
            2.0 * leaving.dot(n) * n - leaving,
            n,
            prim_id,
            Target::Reflected(index),
        );
        let twin = geo.twins[prim_id as usize];
        let glass = geo.material_of(prim_id).glass().copied();
        let flipped = geo.primitives[prim_id as usize].flipped;
        match glass.and_then(|g| g.transmitted_share(leaving, n, flipped)) {
            Some((far, through)) if twin != crate::field::primitive::NO_TWIN => GlassSources {
                reflected,
                refracted: source_along(far, -n, twin, Target::Refracted(index)),
                through,
            },
            _ => GlassSources {
                reflected,
                refracted: Source::NONE,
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
pub(super) fn mirror_arriving(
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
        l += unshot.specular_slot(geo, spec);
    }
    l
}

/// `(i, j, t, slot)` for every T-intersection `t` of ray `(i, j)` of `sub`
/// that has a specular slot, in order.
pub(super) fn slotted<'a>(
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
pub(super) const NO_SOURCE: u32 = u32::MAX;

/// Per subfield, per specular slot, the specular reflectance of the light
/// the slot carries, where a specular reflectance is textured (`ks` read at
/// the slot's point) or has a Fresnel coat (times its reflectance at the
/// angle the slot's direction makes with the normal); empty where neither is.
pub(super) fn slot_ks_of(geo: &FieldGeometry, slots: &[Slots]) -> Vec<Vec<Half3>> {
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
    pub(super) fn ks(&self, geo: &FieldGeometry, k: usize, slot: usize, t: usize) -> Vec3 {
        match self.slot_ks.get(k) {
            Some(ks) => ks[slot].get(),
            None => geo.material_of(geo.subfields[k].prim(t)).ks,
        }
    }

    /// `kd / pi` of element `e`, whose primitive's shade is `shade`.
    #[inline(always)]
    pub(super) fn kd_over_pi(&self, shade: &Shade, e: usize) -> Vec3 {
        match self.element_kd_over_pi.get(e) {
            Some(k) => *k,
            None => shade.kd_over_pi,
        }
    }

    /// Subfield and slot of global specular slot `g`.
    #[inline]
    pub(super) fn locate(&self, g: u32) -> (usize, usize) {
        let k = self.spec_bases.partition_point(|&b| b <= g) - 1;
        (k, (g - self.spec_bases[k]) as usize)
    }
}

/// The unshot radiance leaving T-intersection `t` of subfield `k`.
#[inline(always)]
pub(super) fn unshot_out(
    geo: &FieldGeometry,
    slots: &[Slots],
    unshot: &Unshot,
    k: usize,
    t: usize,
) -> Vec3 {
    unshot_out_but(geo, slots, unshot, k, t, &[])
}

/// [`unshot_out`] without the specular part where `no_specular` (by
/// primitive; empty for none) says so.
#[inline(always)]
pub(super) fn unshot_out_but(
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
