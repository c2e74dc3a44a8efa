//! The build pipeline: scene -> rasterised subfields -> propagated radiance,
//! with the memory check made before anything large is allocated.
//!
//! Owns the order of the phases and their timings; the phases themselves live
//! in `field` and `propagate`.

pub mod checkpoint;

use crate::build::checkpoint::{Checkpoint, CheckpointError, Resumed};
use crate::field::bvh::Bvh;
use crate::field::{
    estimate_tints, FieldGeometry, FieldParams, BUILD_BYTES_PER_TINT, FIELD_BYTES_PER_TINT,
};
use crate::fieldfile::{BuildInfo, CycleBooks, LightField};
pub use crate::memory::{available_memory, current_resident_bytes, peak_resident_bytes};
use crate::propagate::{
    propagation_bytes, Alone, CycleReport, Propagation, PropagationParams, SceneRays, Share,
};
use crate::scene::Scene;
use glam::Vec3;
use std::time::Instant;

/// Hooks through which a build reports progress (all optional no-ops by default).
pub struct BuildHooks<'a> {
    /// Called when a phase starts, with its name and its number of steps.
    pub phase: &'a mut dyn FnMut(&str, u64),
    /// Called from any thread when steps of the current phase are done.
    pub tick: &'a (dyn Fn(u64) + Sync),
    /// Called when a cycle's books close.
    pub cycle: &'a mut dyn FnMut(&CycleReport),
}

/// What a build is expected to hold at its peak, by part (bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// What the process holds before the build (code, the loaded scene).
    pub process: u64,
    /// The field's copy of the primitives, the BVH and the eye's mesh records.
    pub primitives: u64,
    /// Rasterising and linking the geometry.
    pub geometry: u64,
    /// The finished geometry with the propagation state.
    pub propagation: u64,
    /// The field's copy of the textures, the textured triangles' uvs and
    /// the elements' albedos (held through both phases).
    pub textures: u64,
}

impl MemoryEstimate {
    /// The expected peak: the process, the primitives and the larger phase.
    pub fn total(&self) -> u64 {
        self.process + self.primitives + self.textures + self.geometry.max(self.propagation)
    }
}

/// Bytes per primitive beyond the scene's own copy: the field's primitive
/// records and mesh records, the BVH's nodes and references, and the
/// rasteriser's per-thread projections (measured: knot_box's 200 000
/// triangles hold about 400 bytes each over paper_a_front at n = 40 and 200).
const BYTES_PER_PRIMITIVE: u64 = 400;
/// Thread stacks, the allocator's slack and the progress display.
const RUNTIME_BYTES: u64 = 4 << 20;

/// What a field of `scene` with about `elements` elements and `slots`
/// specular slots holds for its textures: a copy of the images (the scene
/// keeps its own), 24 bytes per primitive when a textured object is a mesh
/// (its corners' uvs), per element its albedo twice (the field's and
/// propagation's `kd / pi`) and, when a specular reflectance is textured,
/// each slot's `ks` in half floats.
fn texture_bytes(scene: &Scene, elements: u64, slots: u64) -> u64 {
    let t = &scene.textures;
    if t.is_empty() {
        return 0;
    }
    let images: u64 = t
        .textures
        .iter()
        .map(crate::scene::texture::Texture::bytes)
        .sum();
    let meshes = scene
        .objects
        .iter()
        .zip(&t.objects)
        .any(|(o, m)| m.is_some() && matches!(o.shape, crate::scene::Shape::Mesh(_)));
    let uvs = if meshes {
        scene.primitive_count() as u64 * 24
    } else {
        0
    };
    let specular = t.objects.iter().flatten().any(|o| o.ks.is_some());
    images + uvs + elements * 24 + if specular { slots * 6 } else { 0 }
}

/// The memory a build of `scene` at `params` is expected to need, in bytes
/// (this process's resident memory now plus [`estimate_build_parts`]).
pub fn estimate_build_bytes(scene: &Scene, params: FieldParams) -> u64 {
    estimate_build_parts(scene, params, current_resident_bytes()).total()
}

/// The parts of a build's expected peak, for a process holding `process`
/// bytes before it starts.
pub fn estimate_build_parts(scene: &Scene, params: FieldParams, process: u64) -> MemoryEstimate {
    estimate_build_parts_held(scene, params, process, 1.0)
}

/// [`estimate_build_parts`] for one of the processes of a partitioned
/// build that holds the fraction `held` of the subfields (1 for all): what
/// grows with the T-intersections scales with it; the primitives, the
/// elements and the textures every process holds whole.
pub fn estimate_build_parts_held(
    scene: &Scene,
    params: FieldParams,
    process: u64,
    held: f64,
) -> MemoryEstimate {
    let tints = (estimate_tints(scene, params) as f64 * held.clamp(0.0, 1.0)).ceil() as u64;
    let sided_area =
        |o: &crate::scene::Object| o.shape.area() as f64 * if o.two_sided { 2.0 } else { 1.0 };
    let specular_area: f64 = scene
        .objects
        .iter()
        .filter(|o| o.material.is_specular())
        .map(sided_area)
        .sum();
    let glass_area: f64 = scene
        .objects
        .iter()
        .filter(|o| o.material.glass().is_some())
        .map(sided_area)
        .sum();
    let area: f64 = scene.objects.iter().map(sided_area).sum();
    let (share, glass_share) = if area > 0.0 {
        (specular_area / area, glass_area / area)
    } else {
        (0.0, 0.0)
    };
    let (_, radius) = scene.bounding_sphere();
    let h = 2.0 * radius as f64 / params.n as f64;
    let elements = (area / (h * h)).ceil() as u64;
    // Each T-intersection's primitive is a palette index of 1 byte (counted
    // in FIELD_BYTES_PER_TINT), 2 or 4 when a subfield holds more primitives.
    let palette_bytes = match scene.primitive_count() {
        0..=256 => 0,
        257..=65536 => 1,
        _ => 3,
    };
    MemoryEstimate {
        textures: texture_bytes(scene, elements, (tints as f64 * share) as u64),
        process: process + RUNTIME_BYTES,
        primitives: scene.primitive_count() as u64 * BYTES_PER_PRIMITIVE,
        geometry: tints * BUILD_BYTES_PER_TINT,
        propagation: tints * (FIELD_BYTES_PER_TINT + palette_bytes)
            + propagation_bytes(tints, share, glass_share, elements),
    }
}

/// [`build_field`] without progress or cycle reports (for tests and
/// library users who want only the field).
pub fn build_field_quietly(
    scene: &Scene,
    scene_name: &str,
    params: FieldParams,
    prop: &PropagationParams,
) -> LightField {
    build_field(
        scene,
        scene_name,
        params,
        prop,
        &mut BuildHooks {
            phase: &mut |_, _| {},
            tick: &|_| {},
            cycle: &mut |_| {},
        },
    )
}

/// Rasterises and propagates `scene` into a light field.
pub fn build_field(
    scene: &Scene,
    scene_name: &str,
    params: FieldParams,
    prop: &PropagationParams,
    hooks: &mut BuildHooks,
) -> LightField {
    build_field_resumable(scene, scene_name, params, prop, hooks, None, None, &Alone)
        .expect("a build without checkpoints does no file input or output")
}

/// [`build_field`] that starts from what a checkpoint held (`resumed`, from
/// [`Checkpoint::resume`]) and, with `checkpoint`, saves the geometry after
/// rasterisation and the propagation state after every cycle. The field is
/// the same, bit for bit, however often the build was stopped and resumed
/// (the build record's timings add up the sessions).
///
/// All the processes of `share` (MPI ranks; one process: [`Alone`]) call it
/// together: the propagation's work is split between them (see
/// [`crate::propagate::share`]) and every process returns the field one
/// process would build, bit for bit. Only process 0 should save it, or a
/// checkpoint.
#[allow(clippy::too_many_arguments)]
pub fn build_field_resumable(
    scene: &Scene,
    scene_name: &str,
    params: FieldParams,
    prop: &PropagationParams,
    hooks: &mut BuildHooks,
    resumed: Option<Resumed>,
    checkpoint: Option<&Checkpoint>,
    share: &dyn Share,
) -> Result<LightField, CheckpointError> {
    let (geometry, rasterise_seconds, state) = match resumed {
        Some(Resumed {
            geometry: (geometry, seconds),
            state,
        }) => (geometry, seconds, state),
        None => {
            let k = crate::field::directions::DirectionSet::hemicube(params.m).len() as u64;
            (hooks.phase)("rasterise + link", 2 * k);
            let start = Instant::now();
            // Each process holds only its own subfields where the
            // propagation's look-ups across them are exchanged (see
            // `partitionable`); else every process holds all of them.
            let holders: &dyn Share = if partitionable(scene, prop) {
                share
            } else {
                &Alone
            };
            let geometry = FieldGeometry::build_shared(scene, params, hooks.tick, holders);
            let seconds = start.elapsed().as_secs_f64();
            if let Some(c) = checkpoint {
                (hooks.phase)("checkpoint", 0);
                c.save_geometry(&geometry, seconds)?;
            }
            (geometry, seconds, None)
        }
    };
    let bvh = Bvh::build(scene);
    let rays = BvhRays { bvh: &bvh, scene };
    let (mut state, seconds_before) =
        state.unwrap_or_else(|| (Propagation::start_shared(&geometry, prop, share), 0.0));
    let start = Instant::now();
    let steps = crate::propagate::cycle_steps(&geometry);
    while !state.finished() {
        (hooks.phase)(&format!("cycle {}", state.reports().len() + 1), steps);
        state.step(&geometry, prop, &rays, hooks.tick, hooks.cycle, share);
        if let Some(c) = checkpoint {
            let seconds = seconds_before + start.elapsed().as_secs_f64();
            c.save_state(&state, rasterise_seconds, seconds)?;
        }
    }
    let propagate_seconds = seconds_before + start.elapsed().as_secs_f64();
    let (radiance, reports) = state.into_result();
    Ok(LightField::new(
        geometry,
        radiance,
        scene.views.clone(),
        BuildInfo {
            scene: scene_name.to_string(),
            transport: format!("{:?}", prop.transport).to_lowercase(),
            direct: format!("{:?}", prop.direct).to_lowercase(),
            threshold: prop.threshold,
            max_cycles: prop.max_cycles,
            rasterise_seconds,
            propagate_seconds,
            peak_bytes: peak_resident_bytes(),
            cycles: reports.iter().map(CycleBooks::from).collect(),
            hide_emitters: false,
        },
    ))
}

/// Whether the processes of a build of `scene` by `prop` may each hold only
/// their own subfields: what the propagation reads of other processes'
/// subfields is then resolved once and exchanged (the sources of ideal
/// mirrors and glass, a glossy lobe's samples that fall in other
/// processes' subfields, each asked once of the process holding it, and
/// each cycle the specular values those sources read; the paper's
/// specular deposits). The first bounce read off the field by the smooth
/// transport (`--direct field`) looks up any subfield anew in the first
/// cycle, so that build keeps every subfield on every process.
pub fn partitionable(_scene: &Scene, prop: &PropagationParams) -> bool {
    use crate::propagate::{DirectLighting, Transport};
    match prop.transport {
        Transport::Paper => true,
        Transport::Smooth => prop.direct == DirectLighting::Sampled,
    }
}

/// Exact scene queries through a BVH.
pub struct BvhRays<'a> {
    /// The hierarchy.
    pub bvh: &'a Bvh,
    /// The scene it was built from (for materials).
    pub scene: &'a Scene,
}

impl SceneRays for BvhRays<'_> {
    fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32) -> bool {
        self.bvh.occluded(origin, dir, t_max)
    }

    fn transmittance(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Vec3 {
        thin_glass_transmittance(self.bvh, self.scene, origin, dir, t_max)
    }

    fn emission_seen(&self, origin: Vec3, dir: Vec3) -> Vec3 {
        match self.bvh.intersect(origin, dir, f32::INFINITY) {
            Some(hit) if hit.geometric_normal.dot(dir) < 0.0 => {
                self.scene.objects[hit.object as usize].material.emission
            }
            _ => Vec3::ZERO,
        }
    }

    fn first_surface(&self, origin: Vec3, dir: Vec3) -> Option<(u32, Vec3, Vec3)> {
        self.bvh
            .intersect(origin, dir, f32::INFINITY)
            .map(|hit| (hit.object, hit.point, hit.geometric_normal))
    }
}

/// Panes passed before a shadow ray counts as blocked (a stack of glass).
const MAX_PANES: u32 = 16;

/// [`SceneRays::transmittance`] through the hierarchy: the product of the
/// thin glass panes' `kt (1 - F)` at the angle the ray crosses each, 0 at
/// the first other surface (or past [`MAX_PANES`] panes).
pub fn thin_glass_transmittance(
    bvh: &Bvh,
    scene: &Scene,
    origin: Vec3,
    dir: Vec3,
    t_max: f32,
) -> Vec3 {
    let mut passed = Vec3::ONE;
    let (mut from, mut left) = (origin, t_max);
    for _ in 0..MAX_PANES {
        let Some(hit) = bvh.intersect(from, dir, left) else {
            return passed;
        };
        let material = &scene.objects[hit.object as usize].material;
        let Some(glass) = material.glass().filter(|g| g.thin) else {
            return Vec3::ZERO;
        };
        let cos = hit.geometric_normal.dot(dir).abs();
        passed *= glass.kt * (1.0 - glass.reflectance(cos, false));
        // On past the pane, by a step larger than rounding.
        let step = hit.t + crate::tolerance::PANE_STEP * (1.0 + hit.t);
        from += dir * step;
        left -= step;
        if left <= 0.0 {
            return passed;
        }
    }
    Vec3::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_process_holding_half_the_subfields_needs_half_of_what_grows_with_them() {
        let scene = crate::mitsuba::demo_scene();
        let params = FieldParams { n: 60, m: 6 };
        let all = estimate_build_parts_held(&scene, params, 0, 1.0);
        let half = estimate_build_parts_held(&scene, params, 0, 0.5);
        assert_eq!(all, estimate_build_parts(&scene, params, 0));
        // The primitives and the process are held whole by every process.
        assert_eq!(
            (half.process, half.primitives),
            (all.process, all.primitives)
        );
        let near_half = |a: u64, b: u64| (a as f64 / b as f64 - 0.5).abs() < 0.01;
        assert!(near_half(half.geometry, all.geometry), "{half:?} {all:?}");
        // The elements' state is every process's: more than half remains.
        assert!(half.propagation < all.propagation && 2 * half.propagation > all.propagation);
        assert!(half.total() < all.total());
    }
}
