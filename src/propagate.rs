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

use crate::field::FieldGeometry;
use glam::Vec3;

mod caustics;
mod direct;
mod driver;
mod exact;
mod gather;
mod packed;
mod paper;
mod remote;
pub mod share;
mod specular;
mod statics;
mod storage;

pub use direct::{sample_emitter, sampled_direct, sampled_mirrored};
pub use driver::{propagate, Propagation};

pub use share::{Alone, Share};
use statics::Statics;

pub use crate::field::specular::{Half3, Slots, NO_SLOT};
pub use storage::{propagation_bytes, specular_slots, Radiance};
/// Progress ticks of a cycle's gather (beside one per subfield).
pub const GATHER_STEPS: u64 = 4;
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
    GATHER_STEPS + geo.subfields.len() as u64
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
    /// In a partitioned build, the unshot radiance of the specular slots of
    /// [`Statics::remote`] (other processes' subfields), in its order.
    remote: Vec<Half3>,
}

impl Unshot {
    /// The unshot radiance of global specular slot `g` (from
    /// [`Self::remote`] where another process holds its subfield).
    #[inline]
    fn specular_slot(&self, geo: &FieldGeometry, g: u32) -> Vec3 {
        let st = &self.statics;
        let (k2, s2) = st.locate(g);
        if geo.holds(k2) {
            self.specular[k2][s2].get()
        } else {
            st.remote
                .binary_search(&g)
                .map_or(Vec3::ZERO, |i| self.remote[i].get())
        }
    }
}

/// What the hot loops need of a primitive's material, in one cache line.
struct Shade {
    kd_over_pi: Vec3,
    emission: Vec3,
    diffuse: bool,
    specular: bool,
}
