//! The build pipeline: scene -> rasterised subfields -> propagated radiance,
//! with the memory check made before anything large is allocated.
//!
//! Owns the order of the phases and their timings; the phases themselves live
//! in `field` and `propagate`.

use crate::bvh::Bvh;
use crate::checkpoint::{Checkpoint, CheckpointError, Resumed};
use crate::field::{
    estimate_tints, FieldGeometry, FieldParams, BUILD_BYTES_PER_TINT, FIELD_BYTES_PER_TINT,
};
use crate::fieldfile::{BuildInfo, CycleBooks, LightField};
use crate::propagate::{propagation_bytes, CycleReport, Propagation, PropagationParams, SceneRays};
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

/// The memory a build of `scene` at `params` is expected to need, in bytes.
pub fn estimate_build_bytes(scene: &Scene, params: FieldParams) -> u64 {
    let tints = estimate_tints(scene, params);
    let specular_area: f64 = scene
        .objects
        .iter()
        .filter(|o| o.material.is_specular())
        .map(|o| o.shape.area() as f64)
        .sum();
    let area: f64 = scene.objects.iter().map(|o| o.shape.area() as f64).sum();
    let share = if area > 0.0 {
        specular_area / area
    } else {
        0.0
    };
    let (_, radius) = scene.bounding_sphere();
    let h = 2.0 * radius as f64 / params.n as f64;
    let elements = (area / (h * h)).ceil() as u64;
    // The larger of the two phases: linking the geometry, or the finished
    // geometry with the propagation state.
    let geometry = tints * BUILD_BYTES_PER_TINT;
    let propagation = tints * FIELD_BYTES_PER_TINT + propagation_bytes(tints, share, elements);
    // The process itself (code, scene, BVH, thread stacks).
    const PROCESS_BYTES: u64 = 40 << 20;
    geometry.max(propagation) + PROCESS_BYTES
}

/// Memory the system reports as available, in bytes (None if unknown).
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resident memory of this process now, in bytes (0 if unknown).
pub fn current_resident_bytes() -> u64 {
    proc_status_kib("VmRSS:") * 1024
}

/// A `/proc/self/status` line's value in KiB (0 if unknown).
fn proc_status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| {
            t.lines().find(|l| l.starts_with(key)).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<u64>().ok())
            })
        })
        .unwrap_or(0)
}

/// Peak resident memory of this process so far, in bytes (0 if unknown).
pub fn peak_resident_bytes() -> u64 {
    proc_status_kib("VmHWM:") * 1024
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
    build_field_resumable(scene, scene_name, params, prop, hooks, None, None)
        .expect("a build without checkpoints does no file input or output")
}

/// [`build_field`] that starts from what a checkpoint held (`resumed`, from
/// [`Checkpoint::resume`]) and, with `checkpoint`, saves the geometry after
/// rasterisation and the propagation state after every cycle. The field is
/// the same, bit for bit, however often the build was stopped and resumed
/// (the build record's timings add up the sessions).
pub fn build_field_resumable(
    scene: &Scene,
    scene_name: &str,
    params: FieldParams,
    prop: &PropagationParams,
    hooks: &mut BuildHooks,
    resumed: Option<Resumed>,
    checkpoint: Option<&Checkpoint>,
) -> Result<LightField, CheckpointError> {
    let (geometry, rasterise_seconds, state) = match resumed {
        Some(Resumed {
            geometry: (geometry, seconds),
            state,
        }) => (geometry, seconds, state),
        None => {
            let k = crate::directions::DirectionSet::hemicube(params.m).len() as u64;
            (hooks.phase)("rasterise + link", 2 * k);
            let start = Instant::now();
            let geometry = FieldGeometry::build(scene, params, hooks.tick);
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
    let (mut state, seconds_before) = state.unwrap_or_else(|| (Propagation::start(&geometry), 0.0));
    let start = Instant::now();
    let steps = crate::propagate::cycle_steps(&geometry);
    while !state.finished() {
        (hooks.phase)(&format!("cycle {}", state.reports().len() + 1), steps);
        state.step(&geometry, prop, &rays, hooks.tick, hooks.cycle);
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
        },
    ))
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
