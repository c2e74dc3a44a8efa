//! The cycle driver: one [`Propagation`] state stepped a cycle at a time,
//! its energy books (absorbed power summed at the receivers, independently
//! of what was shot), and the state's exact encoding for checkpoints.

use super::gather::gather_smooth;
use super::paper::push_paper;
use super::statics::statics_of;
use super::storage::{add_half3, sum_half3};
use super::{
    Alone, CycleReport, Half3, NextCycle, PropagationParams, Radiance, SceneRays, Share, Slots,
    Transport, Unshot,
};
use crate::field::FieldGeometry;
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// Propagates radiance through `geo` in cycles until the unshot power falls
/// below the threshold or the cycle limit is reached. `rays` answers shadow
/// rays for sampled direct light. `on_cycle` receives each cycle's books as
/// it closes.
pub fn propagate(
    geo: &FieldGeometry,
    params: &PropagationParams,
    rays: &dyn SceneRays,
    progress: &(dyn Fn(u64) + Sync),
    on_cycle: &mut dyn FnMut(&CycleReport),
) -> (Radiance, Vec<CycleReport>) {
    let mut state = Propagation::start(geo);
    while !state.finished() {
        state.step(geo, params, rays, progress, on_cycle, &Alone);
    }
    state.into_result()
}

/// A propagation between two cycles: the radiance gathered so far, the light
/// still to shoot, and the books of the cycles done. Stepping it from a
/// decoded copy gives the same bytes as stepping the original.
pub struct Propagation {
    radiance: Radiance,
    unshot: Unshot,
    /// The cycle the next step closes the books of.
    cycle: u32,
    /// Power the unshot light carries, and the part of it that leaves the scene.
    shot: Vec3,
    escaped: Vec3,
    /// Power the emitters shot in cycle 0.
    emitted: Vec3,
    reports: Vec<CycleReport>,
    finished: bool,
    /// Arrays of the last shot light, reused for the next cycle's output.
    spare: Option<Vec<Vec<Half3>>>,
}

impl Propagation {
    /// The state before cycle 0: only the emission is unshot.
    pub fn start(geo: &FieldGeometry) -> Self {
        Self::start_shared(geo, &PropagationParams::default(), &Alone)
    }

    /// [`Self::start`] by all the processes of `share` together (each
    /// resolving what its own subfields need of the statics; a partitioned
    /// smooth build's glossy lobes as `params` sample them).
    pub fn start_shared(
        geo: &FieldGeometry,
        params: &PropagationParams,
        share: &dyn Share,
    ) -> Self {
        let radiance = Radiance::zero(geo);
        // (The paper's push reads no lobe through the statics.)
        let lobes = match params.transport {
            Transport::Smooth => params.glossy_samples,
            Transport::Paper => 0,
        };
        let statics = statics_of(geo, &radiance.slots, share, lobes);
        let statics = std::sync::Arc::new(statics);
        let unshot = Unshot {
            irradiance: radiance.irradiance.clone(),
            specular: radiance.specular.clone(),
            emission: true,
            mirrored_emission: false,
            delivered: Vec3::ZERO,
            remote: vec![Half3::default(); statics.remote.len()],
            statics,
        };
        let (shot, escaped) = shot_and_escaped(geo, &unshot, share);
        Propagation {
            radiance,
            unshot,
            cycle: 0,
            shot,
            escaped,
            emitted: shot,
            reports: Vec::new(),
            finished: false,
            spare: None,
        }
    }

    /// Whether the books are closed (threshold or cycle limit reached).
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The books of the cycles done so far.
    pub fn reports(&self) -> &[CycleReport] {
        &self.reports
    }

    /// The radiance and the books (call when [`finished`](Self::finished)).
    pub fn into_result(self) -> (Radiance, Vec<CycleReport>) {
        (self.radiance, self.reports)
    }

    /// Shoots the unshot light once: computes what the receivers take in,
    /// closes this cycle's books (reported through `on_cycle`, one report,
    /// or two when the next cycle has too little left to shoot). All the
    /// processes of `share` (one process: [`Alone`]) step together: each
    /// computes its share of the cycle and all end it with the same state,
    /// the state one process would hold.
    pub fn step(
        &mut self,
        geo: &FieldGeometry,
        params: &PropagationParams,
        rays: &dyn SceneRays,
        progress: &(dyn Fn(u64) + Sync),
        on_cycle: &mut dyn FnMut(&CycleReport),
        share: &dyn Share,
    ) {
        if self.finished {
            return;
        }
        let cycle_start = Instant::now();
        let cycle = self.cycle;
        if cycle + 1 >= params.max_cycles {
            // Stopping by count: what was shot is neither absorbed nor
            // escaped yet: it stays unshot.
            self.close(
                CycleReport {
                    cycle,
                    shot: self.shot,
                    unshot: self.shot,
                    seconds: cycle_start.elapsed().as_secs_f64(),
                    ..CycleReport::default()
                },
                on_cycle,
            );
            return;
        }
        let next = self.shoot(geo, params, rays, progress, share);
        // What the lights that are no surface delivered is booked as shot
        // (and emitted) this cycle: their light that escapes the scene
        // without meeting it is in no book.
        self.shot += next.delivered;
        self.emitted += next.delivered;
        let (next_shot, next_escaped) = shot_and_escaped(geo, &next, share);
        let absorbed = absorbed_at_receivers(geo, &self.radiance.slots, &next, share);
        let report = CycleReport {
            cycle,
            shot: self.shot,
            absorbed,
            escaped: self.escaped,
            unshot: next_shot,
            residual: self.shot - absorbed - self.escaped - next_shot,
            seconds: cycle_start.elapsed().as_secs_f64(),
        };
        on_cycle(&report);
        self.reports.push(report);
        self.accumulate(next);
        self.shot = next_shot;
        self.escaped = next_escaped;
        self.cycle += 1;
        if self.shot.max_element() <= params.threshold * self.emitted.max_element() {
            // Nothing left worth shooting: close the books with what remains unshot.
            self.close(
                CycleReport {
                    cycle: self.cycle,
                    shot: self.shot,
                    unshot: self.shot,
                    ..CycleReport::default()
                },
                on_cycle,
            );
        }
    }

    /// This cycle's transport: what the receivers take in from the light
    /// unshot now, by the smooth gather or the paper's push.
    fn shoot(
        &mut self,
        geo: &FieldGeometry,
        params: &PropagationParams,
        rays: &dyn SceneRays,
        progress: &(dyn Fn(u64) + Sync),
        share: &dyn Share,
    ) -> Unshot {
        let number = self.cycle + 1;
        let next = NextCycle {
            number,
            spare: self.spare.take().unwrap_or_default(),
        };
        let slots = &self.radiance.slots;
        match params.transport {
            Transport::Smooth => gather_smooth(
                geo,
                params,
                slots,
                &self.unshot,
                rays,
                next,
                progress,
                share,
            ),
            Transport::Paper => push_paper(
                geo,
                params,
                slots,
                &self.unshot,
                rays,
                number,
                progress,
                share,
            ),
        }
    }

    /// Adds what this cycle's receivers took in to the radiance and makes it
    /// the light to shoot next; the arrays just shot hold the next cycle's
    /// output (no reallocation, so the allocator's footprint stays flat
    /// over the cycles).
    fn accumulate(&mut self, next: Unshot) {
        for (total, add) in self.radiance.irradiance.iter_mut().zip(&next.irradiance) {
            *total += *add;
        }
        self.radiance
            .specular
            .par_iter_mut()
            .zip(next.specular.par_iter())
            .for_each(|(total, add)| add_half3(total, add));
        self.spare = Some(std::mem::replace(&mut self.unshot, next).specular);
    }

    /// Ends the propagation with `report`.
    fn close(&mut self, report: CycleReport, on_cycle: &mut dyn FnMut(&CycleReport)) {
        on_cycle(&report);
        self.reports.push(report);
        self.finished = true;
    }

    /// The state's exact bytes (little endian; radiance in the precision it
    /// is held in, so [`decode`](Self::decode) restores it bit for bit).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&self.cycle.to_le_bytes());
        out.push(self.finished as u8);
        out.push(self.unshot.emission as u8);
        out.push(self.unshot.mirrored_emission as u8);
        for v in [self.shot, self.escaped, self.emitted] {
            put_vec3(&mut out, v);
        }
        out.extend_from_slice(&(self.reports.len() as u32).to_le_bytes());
        for r in &self.reports {
            out.extend_from_slice(&r.cycle.to_le_bytes());
            for v in [r.shot, r.absorbed, r.escaped, r.unshot, r.residual] {
                put_vec3(&mut out, v);
            }
            out.extend_from_slice(&r.seconds.to_le_bytes());
        }
        for irradiance in [&self.radiance.irradiance, &self.unshot.irradiance] {
            out.extend_from_slice(&(irradiance.len() as u64).to_le_bytes());
            for &v in irradiance {
                put_vec3(&mut out, v);
            }
        }
        for specular in [&self.radiance.specular, &self.unshot.specular] {
            out.extend_from_slice(&(specular.len() as u32).to_le_bytes());
            for sub in specular {
                out.extend_from_slice(&(sub.len() as u64).to_le_bytes());
                out.extend_from_slice(bytemuck::cast_slice(sub));
            }
        }
        out
    }

    /// Restores a state of a propagation over `geo` from [`encode`](Self::encode)'s
    /// bytes, checking every count against `geo`.
    pub fn decode(geo: &FieldGeometry, bytes: &[u8]) -> Result<Self, String> {
        let mut state = Propagation::start(geo);
        let mut r = Reader { bytes, at: 0 };
        state.cycle = r.u32()?;
        state.finished = r.flag()?;
        state.unshot.emission = r.flag()?;
        state.unshot.mirrored_emission = r.flag()?;
        state.shot = r.vec3()?;
        state.escaped = r.vec3()?;
        state.emitted = r.vec3()?;
        let reports = r.u32()? as usize;
        if reports > r.remaining() / 72 {
            return Err(format!("{reports} cycle reports in {} bytes", bytes.len()));
        }
        for _ in 0..reports {
            let cycle = r.u32()?;
            let [shot, absorbed, escaped, unshot, residual] =
                [r.vec3()?, r.vec3()?, r.vec3()?, r.vec3()?, r.vec3()?];
            let seconds = f64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes"));
            state.reports.push(CycleReport {
                cycle,
                shot,
                absorbed,
                escaped,
                unshot,
                residual,
                seconds,
            });
        }
        let elements = geo.elements.len();
        for irradiance in [&mut state.radiance.irradiance, &mut state.unshot.irradiance] {
            let count = r.u64()?;
            if count != elements as u64 {
                return Err(format!(
                    "{count} element irradiances, the field has {elements}"
                ));
            }
            for v in irradiance.iter_mut() {
                *v = r.vec3()?;
            }
        }
        for specular in [&mut state.radiance.specular, &mut state.unshot.specular] {
            let subfields = r.u32()? as usize;
            if subfields != specular.len() {
                return Err(format!(
                    "{subfields} subfields of specular radiance, the field has {}",
                    specular.len()
                ));
            }
            for (k, sub) in specular.iter_mut().enumerate() {
                let count = r.u64()?;
                if count != sub.len() as u64 {
                    return Err(format!(
                        "subfield {k}: {count} specular values, the field has {}",
                        sub.len()
                    ));
                }
                let raw = r.take(sub.len() * std::mem::size_of::<Half3>())?;
                bytemuck::cast_slice_mut::<Half3, u8>(sub).copy_from_slice(raw);
            }
        }
        if r.remaining() != 0 {
            return Err(format!("{} bytes past the end of the state", r.remaining()));
        }
        Ok(state)
    }
}

fn put_vec3(out: &mut Vec<u8>, v: Vec3) {
    for c in v.to_array() {
        out.extend_from_slice(&c.to_le_bytes());
    }
}

/// Reads little-endian values off a byte slice, failing past its end.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.remaining() {
            return Err(format!("the state ends early (at byte {})", self.at));
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    fn flag(&mut self) -> Result<bool, String> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("flag byte {b} at {}", self.at - 1)),
        }
    }

    fn vec3(&mut self) -> Result<Vec3, String> {
        let mut c = [0.0f32; 3];
        for v in &mut c {
            *v = f32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes"));
        }
        Ok(Vec3::from_array(c))
    }
}

/// Total unshot power `sum L h^2 dw`, and the part of it that leaves the
/// scene (no partner along the ray), from the static étendues: O(elements +
/// specular slots) instead of a sweep over every T-intersection.
fn shot_and_escaped(geo: &FieldGeometry, unshot: &Unshot, share: &dyn Share) -> (Vec3, Vec3) {
    let st = &unshot.statics;
    let (mut shot, mut escaped) = if unshot.emission {
        st.emitted
    } else {
        (Vec3::ZERO, Vec3::ZERO)
    };
    for (e, irradiance) in unshot.irradiance.iter().enumerate() {
        let shade = &st.shades[geo.elements.prim[e] as usize];
        if shade.diffuse {
            let l = st.kd_over_pi(shade, e) * *irradiance;
            shot += l * st.element_etendue[e].0;
            escaped += l * st.element_etendue[e].1;
        }
    }
    let h2 = geo.grid.h * geo.grid.h;
    let per_subfield: Vec<[Vec3; 2]> = unshot
        .specular
        .par_iter()
        .enumerate()
        .map(|(k, spec)| {
            let w = h2 * geo.directions.get(k).weight;
            let sum = sum_half3(spec);
            let gone: Vec3 = st.slot_escapes[k]
                .iter()
                .map(|&s| spec[s as usize].get())
                .sum();
            [sum * w, gone * w]
        })
        .collect();
    for [a, b] in super::remote::complete_per_subfield(geo, share, per_subfield) {
        shot += a;
        escaped += b;
    }
    (shot, escaped)
}

/// The power the receivers absorb of what arrives at them, summed at the
/// receivers (not derived from what was shot): a diffuse element of area
/// `A` receiving irradiance `E` absorbs `(1 - kd - ks) E A`; the light a
/// purely specular surface reflects is `ks` of what reached it, so it
/// absorbed `(1 - ks) / ks` times that (glass: with `ks` what it reflects
/// and transmits together). The element's area is the one the
/// field carries its light on (its étendue over its hemisphere's `sum |cos| dw`).
fn absorbed_at_receivers(
    geo: &FieldGeometry,
    slots: &[Slots],
    received: &Unshot,
    share: &dyn Share,
) -> Vec3 {
    let st = &received.statics;
    let mut absorbed = Vec3::ZERO;
    // Per object: a coat's `ks` reflects its mean Fresnel reflectance of uniform light.
    let object_ks: Vec<Vec3> = geo
        .materials
        .iter()
        .map(|m| match (m.coat, m.glass()) {
            (crate::scene::Coat::None, _) => m.ks,
            // Glass passes on what it reflects and what it transmits:
            // `ks F + kt (1 - F)` of what reached it, F at its mean.
            (coat, Some(glass)) => {
                let f = coat.mean_specular();
                m.ks * f + glass.kt * (Vec3::ONE - f)
            }
            (coat, None) => m.ks * coat.mean_specular(),
        })
        .collect();
    for (e, &irradiance) in received.irradiance.iter().enumerate() {
        let object = geo.primitives[(geo.elements.prim[e] & !crate::field::SAME) as usize].object;
        let hemisphere = st.hemisphere[e];
        if hemisphere > 0.0 {
            let area = st.element_etendue[e].0 / hemisphere;
            let kd = geo.element_kd(e);
            let ks = object_ks[object as usize];
            absorbed += (Vec3::ONE - kd - ks).max(Vec3::ZERO) * irradiance * area;
        }
    }
    let h2 = geo.grid.h * geo.grid.h;
    let per_subfield: Vec<[Vec3; 2]> = received
        .specular
        .par_iter()
        .enumerate()
        .map(|(k, spec)| {
            let sub = &geo.subfields[k];
            let mut total = Vec3::ZERO;
            for (slot, t) in slots[k].tints().enumerate() {
                let material = geo.material_of(sub.primitive(t));
                if material.kd != Vec3::ZERO {
                    continue;
                }
                let ks = match material.glass() {
                    Some(_) => object_ks[geo.primitives[sub.primitive(t) as usize].object as usize],
                    None => received.statics.ks(geo, k, slot, t),
                };
                let keep = Vec3::select(ks.cmpgt(Vec3::ZERO), (Vec3::ONE - ks) / ks, Vec3::ZERO);
                total += keep * spec[slot].get();
            }
            [total * h2 * geo.directions.get(k).weight, Vec3::ZERO]
        })
        .collect();
    absorbed
        + super::remote::complete_per_subfield(geo, share, per_subfield)
            .into_iter()
            .map(|[a, _]| a)
            .sum::<Vec3>()
}
