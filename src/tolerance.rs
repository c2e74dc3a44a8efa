//! The pipeline's numerical tolerances, named in one place: how far a ray
//! leaving a surface is lifted off it, how far short of a light a shadow
//! ray stops, how deep a look-up of a surface along a ray reaches, when two
//! hits along a ray tie, how far beyond its edges a triangle still counts,
//! and when two planes are one.
//!
//! Each is larger than the rounding it absorbs and smaller than any feature
//! of a scene it could hide; lengths are relative to the scene's bounding
//! radius or to the field's cell where a fixed length would not scale.

/// How far a ray leaving a surface is lifted off it, and how far a ray must
/// travel before it can meet a surface, in units of the scene's bounding
/// radius ([`surface_offset`]).
pub const SURFACE_OFFSET: f32 = 1e-4;

/// [`SURFACE_OFFSET`] for a scene (a field) of bounding radius `radius`.
#[inline]
pub fn surface_offset(radius: f32) -> f32 {
    SURFACE_OFFSET * radius
}

/// The fraction of its length by which a shadow ray toward a point on a
/// light stops short of it, so that it does not meet the light itself.
pub const SHADOW_SHORTFALL: f32 = 1e-3;

/// The length of a shadow ray toward a point on a light at distance `dist`.
#[inline]
pub fn short_of_light(dist: f32) -> f32 {
    dist * (1.0 - SHADOW_SHORTFALL)
}

/// The cosine below which a look-up's depth tolerance stops growing
/// ([`depth_tolerance`]): grazing angles count as this one.
pub const GRAZING_DEPTH_COS: f32 = 0.05;

/// Depth tolerance, for cell size `h`, of a look-up of a surface's
/// T-intersection near a point when the ray meets the surface at `cos` to
/// its normal (the surface's depth changes by up to `h tan` across a cell):
/// the one form the transport and the eye share.
#[inline]
pub fn depth_tolerance(h: f32, cos: f32) -> f32 {
    let c = cos.abs().max(GRAZING_DEPTH_COS);
    h * (1.0 + (1.0 - c * c).sqrt() / c)
}

/// Two hits along one eye ray closer than this (in scene units) are at the
/// same place, and the tie goes by a rule (the facing one, the first
/// primitive) rather than by rounding.
pub const HIT_TIE: f32 = 1e-6;

/// How far beyond its edges, in cells of the field's grid, a triangle's
/// plane still counts as the triangle in the eye's march (the edge a ray
/// passes between two triangles of a mesh belongs to one of them).
pub const TRIANGLE_MARGIN: f32 = 0.05;

/// How far past a thin pane a shadow ray resumes, relative to `1 + t` (it
/// must leave the pane's plane behind whatever the distance).
pub const PANE_STEP: f32 = 1e-5;

/// Depth, in cells of the field's grid, within which two hits along one
/// ray are the same place when the eye's coverage is checked against exact
/// ray casting.
pub const COVERAGE_DEPTH_CELLS: f32 = 0.5;

/// Two unit normals whose dot product exceeds `1 - COPLANAR_COS` are one
/// direction (a flat mesh's triangles, a flat mirror's corners).
pub const COPLANAR_COS: f32 = 1e-6;

/// A triangle whose vertex normals all lie within `1 - FLAT_NORMALS_COS` of
/// its plane's normal is flat (it may reflect as a flat mirror).
pub const FLAT_NORMALS_COS: f32 = 1e-5;

/// Two planes of the same direction whose offsets differ by less than this
/// fraction of the scene's bounding radius (at least 1) are one plane.
pub const COPLANAR_OFFSET: f32 = 1e-5;

/// The reference path tracer's lift off a surface, relative to the scene's
/// radius. It is the path tracer's own, kept apart from
/// [`SURFACE_OFFSET`] so that the reference stays an independent check of
/// the field.
pub const PATH_OFFSET: f32 = 2e-5;

/// The reference path tracer's shadow-ray shortfall (its own, as
/// [`PATH_OFFSET`] is).
pub const PATH_SHADOW_SHORTFALL: f32 = 1e-4;

/// A ray whose direction's cosine with a plane's normal is below this runs
/// along the plane: it meets it nowhere in particular.
pub const GRAZING_COS: f32 = 1e-6;
