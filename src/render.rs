//! Forming images from a propagated field, in constant time per frame.
//!
//! Two eyes:
//! - [`Reconstruction::Lens`]: the paper's section 5. A thin lens (a square planar
//!   polygon) is rasterised into every subfield; each ray striking it carries
//!   the radiance of the segment holding the lens point, is refracted by the
//!   thin-lens formula through the subfield's focal point and accumulated on
//!   the image-plane pixel it reaches.
//! - pixel-driven (default): each pixel's camera ray (pinhole, or thin lens
//!   with lens samples) is looked up in the field, either with the paper's
//!   nearest ray ([`Reconstruction::Nearest`]) or interpolated with depth
//!   correction ([`Reconstruction::Interpolated`]): the surface point the
//!   ray sees is found by marching the ray through the nearest subfield's
//!   cells (and meeting the candidate primitives exactly), then diffuse light
//!   is read from the elements around that point and specular light is
//!   followed through the field again.
//!
//! The cost per pixel or per subfield never depends on the number of objects
//! as such: a march costs one step per cell, or one jump per block of cells
//! whose depth range the ray does not come near, plus a test per
//! T-intersection near the ray in the cells it crosses before its first hit;
//! so it grows only with how much surface lies close to the ray on its way.
//! The look-ups after it stay in memory the march has just read (a curved
//! primitive's elements are read through the subfield walked) or in one
//! fixed subfield per planar primitive, so that neighbouring pixels share
//! cache lines however many objects there are.

pub mod coverage;

use crate::fieldfile::LightField;
use crate::image::Image;
use crate::scene::View;

mod anchors;
mod cells;
mod defocus;
mod edges;
mod exact;
mod frame;
mod hits;
mod lookup;
mod march;
mod order;
mod paper_lens;
mod shading;
mod walk;

pub use anchors::nearest_radiance;
pub use frame::{first_surfaces, render_counted};
pub use hits::march;

pub use lookup::{
    interpolated_irradiance, interpolated_radiance, irradiance_maps, searched_irradiance,
    stored_radiance,
};

/// How an image is formed from the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Reconstruction {
    /// Pixel-driven: nearest direction, nearest ray (the paper's approximation).
    Nearest,
    /// Pixel-driven: depth-corrected interpolation over neighbouring rays and directions.
    #[default]
    Interpolated,
    /// The paper's eye: a thin lens rasterised into the subfields and an image plane.
    Lens,
}

/// How the default (interpolated) eye forms a thin lens's depth of field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ThinLens {
    /// Every lens sample's ray marched through the field and shaded (16
    /// per pixel unless [`RenderSettings::samples`] says otherwise).
    #[default]
    Sampled,
    /// Each lens sample's ray followed across the pinhole frame of the same
    /// view by its depth, taking the radiance of the pixel it meets, and
    /// marched through the field only where it passes behind a jump in
    /// depth (what the lens sees and the pinhole cannot) or meets an edge
    /// pixel; in-focus pixels keep the pinhole frame's radiance. The same
    /// FLIP as sampled on the thin-lens scenes at 2.5-5x less time, but
    /// still 4-6x a pinhole frame (docs/performance.md, "Thin lens").
    Traced,
}

/// How the interpolated eye finds the first surface along a ray (a pixel's,
/// a mirror's or glass's bounce, a glossy lobe's sample).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Visibility {
    /// Cast through a bounding volume hierarchy over the field's primitives
    /// (built on first use): the surface the ray meets first, exactly, for
    /// every pixel; the light there is still read from the field.
    #[default]
    Exact,
    /// Marched through the nearest subfield's cells, meeting the primitives
    /// of the T-intersections near the ray exactly (and walking a dense
    /// mesh to the triangle the ray crosses); the default frame marches
    /// every fourth pixel and meets the pixels between among what their
    /// anchors met. Visibility from the field alone, as the paper's eye.
    Field,
}

/// Per-frame settings; none of them needs a rebuild.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image formation.
    pub reconstruction: Reconstruction,
    /// Samples per pixel (pixel area and lens); 0 chooses 1 for a pinhole and 16 for a thin lens.
    pub samples: u32,
    /// How many specular bounces are followed through the field before the
    /// stored radiance is used.
    pub specular_depth: u32,
    /// Samples of a glossy lobe at the first bounce.
    pub glossy_samples: u32,
    /// Lens half-size for the paper eye when the view is a pinhole, in
    /// direction cells seen from the plane in focus.
    pub paper_lens_cells: f32,
    /// March every pixel's ray (and its mirror bounce) through the field,
    /// rather than only every fourth pixel's and meeting the primitives
    /// those met for the pixels between (one ray per pixel, interpolated).
    pub march_every_pixel: bool,
    /// More rays spread over each pixel on an edge (a silhouette against
    /// what lies behind) of the default frame, averaged with its centre
    /// ray's; 0 takes the centre ray alone, as the paper's eye does.
    pub edge_samples: u32,
    /// Show the emitters and the environment seen straight from the eye
    /// black, as Mitsuba's `hide_emitters` does (they still light the
    /// scene and show in reflections); a field built from a scene that
    /// asks for it ([`crate::fieldfile::BuildInfo::hide_emitters`]) is
    /// rendered so whatever this says.
    pub hide_emitters: bool,
    /// How a view with an aperture is formed by the interpolated eye.
    pub thin_lens: ThinLens,
    /// How the interpolated eye finds the surfaces its rays meet.
    pub visibility: Visibility,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl RenderSettings {
    /// The default settings, as a constant.
    pub const DEFAULT: RenderSettings = RenderSettings {
        reconstruction: Reconstruction::Interpolated,
        samples: 0,
        specular_depth: 2,
        glossy_samples: 8,
        paper_lens_cells: 1.0,
        march_every_pixel: false,
        edge_samples: 4,
        hide_emitters: false,
        thin_lens: ThinLens::Sampled,
        visibility: Visibility::Exact,
    };
}

/// Renders `view` of `field`.
pub fn render(field: &LightField, view: &View, settings: &RenderSettings) -> Image {
    render_counted(field, view, settings).0
}

/// What a frame's marches through the field did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounts {
    /// Rays marched through the field: anchor pixels, pixels between them
    /// that could not be met among their anchors' primitives, and mirror
    /// bounces (or every pixel's rays with [`RenderSettings::march_every_pixel`]).
    pub marches: u64,
    /// Cells those marches stepped through one by one (blocks jumped over
    /// uncounted).
    pub cells: u64,
    /// Samples (T-intersections) they read in those cells.
    pub samples: u64,
    /// Samples whose primitive they met exactly against the ray.
    pub tests: u64,
    /// Pixels whose first surface was met among their anchors' primitives,
    /// without a march.
    pub met_pixels: u64,
    /// Primitives met exactly for pixels between anchors: those their
    /// anchors' marches met, one per pixel where the anchors agree on one
    /// surface, more where a silhouette passes between them.
    pub among_tests: u64,
    /// Mesh triangles the marches' walks visited (from a triangle the field
    /// sampled to the one the ray crosses, [`walk`]).
    pub walk_steps: u64,
    /// Rays cast through the hierarchy of [`Visibility::Exact`].
    pub casts: u64,
}

impl FrameCounts {
    fn add(&mut self, o: FrameCounts) {
        self.marches += o.marches;
        self.cells += o.cells;
        self.samples += o.samples;
        self.tests += o.tests;
        self.met_pixels += o.met_pixels;
        self.among_tests += o.among_tests;
        self.walk_steps += o.walk_steps;
        self.casts += o.casts;
    }
}

thread_local! {
    /// What this thread's marches did since its last [`Tally::flush`].
    static MARCH_COUNTS: std::cell::Cell<FrameCounts> = const {
        std::cell::Cell::new(FrameCounts {
            marches: 0,
            cells: 0,
            samples: 0,
            tests: 0,
            met_pixels: 0,
            among_tests: 0,
            walk_steps: 0,
            casts: 0,
        })
    };
}

/// A frame's counts, gathered from the threads at the end of each row.
#[derive(Default)]
struct Tally(std::sync::Mutex<FrameCounts>);

impl Tally {
    /// Adds this thread's counts since its last flush, `met_pixels` and
    /// `among_tests`.
    fn flush(&self, met_pixels: u64, among_tests: u64) {
        let mut c = MARCH_COUNTS.with(|m| m.take());
        c.met_pixels += met_pixels;
        c.among_tests += among_tests;
        if let Ok(mut total) = self.0.lock() {
            total.add(c);
        }
    }

    fn total(self) -> FrameCounts {
        self.0.into_inner().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::anchors::Bounce;
    use super::shading::shade;
    use super::*;
    use crate::build::{build_field, BuildHooks};
    use crate::field::FieldParams;
    use crate::field::SurfaceHit;
    use crate::propagate::PropagationParams;
    use glam::Vec3;

    #[test]
    fn a_bounce_from_where_two_walls_meet_meets_the_other_wall() {
        let field = build_field(
            &crate::mitsuba::demo_scene(),
            "test",
            FieldParams { n: 80, m: 6 },
            &PropagationParams::default(),
            &mut BuildHooks {
                phase: &mut |_, _| {},
                tick: &|_| {},
                cycle: &mut |_| {},
            },
        );
        let geo = &field.geometry;
        // The demo's glossy wall (facing -x) and the floor (facing +y).
        let facing = |n: Vec3| {
            (0..geo.primitives.len() as u32)
                .find(|&p| geo.planes[p as usize].truncate().dot(n) > 0.999)
                .expect("wall")
        };
        let wall = facing(Vec3::NEG_X);
        assert!(geo.materials[geo.primitives[wall as usize].object as usize].is_specular());
        // Planes are `n . x = w`.
        let floor_y = geo.planes[facing(Vec3::Y) as usize].w;
        let wall_x = -geo.planes[wall as usize].w;
        let eye = field.views[0].origin;
        let settings = RenderSettings::default();
        let seen = |p: Vec3| {
            let d = (p - eye).normalize();
            let hit = SurfaceHit {
                t: (p - eye).length(),
                point: p,
                prim: wall,
            };
            let k = geo.directions.nearest(d).index as usize;
            shade(&field, d, &hit, k, 0, &settings, 0, Bounce::March)
        };
        // On the line where the wall meets the floor, and a cell above it:
        // the wall's reflection of the floor is there in both.
        let edge = seen(Vec3::new(wall_x, floor_y, 0.0));
        let above = seen(Vec3::new(wall_x, floor_y + geo.grid.h, 0.0));
        assert!(
            edge.length() > 0.7 * above.length(),
            "at the edge {edge}, a cell above {above}"
        );
    }
}
