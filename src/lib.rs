//! vlf: virtual light fields.
//!
//! The pipeline reads top-down, one module per stage (docs/design.md): a
//! [`scene`] (from [`mitsuba`] XML) is cut into parallel subfields along a
//! hemicube of directions and its objects are rasterised into the
//! [`field`]; radiance is propagated from the emitters in progressive
//! refinement cycles ([`propagate`]); the result is persisted
//! ([`fieldfile`]), the whole run driven by [`build`]; images are formed
//! from it in constant time per frame ([`render`]) and walked through
//! ([`viewer`]). [`reference`] is an independent path tracer over the same
//! scene model and [`metrics`] compares images.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod atomic_write;
pub mod build;
pub mod field;
pub mod fieldfile;
pub mod image;
pub mod intersect;
pub mod memory;
pub mod metrics;
pub mod mitsuba;
pub mod propagate;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod share;
pub mod tolerance;
pub mod viewer;
