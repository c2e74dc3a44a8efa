//! vlf: virtual light fields.
//!
//! The pipeline reads top-down: a [`scene`] (from [`mitsuba`] XML) is cut into
//! parallel subfields along a hemicube of [`directions`]; objects are rasterised
//! into the [`field`]; radiance is propagated from the emitters in progressive
//! refinement cycles ([`propagate`]); the result is persisted ([`fieldfile`])
//! and images are formed from it in constant time per frame ([`render`]).
//! [`reference`] is an independent path tracer over the same scene model and
//! [`metrics`] compares images.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod atomic_write;
pub mod build;
pub mod bvh;
pub mod checkpoint;
pub mod coat;
pub mod codec;
pub mod coverage;
pub mod directions;
#[cfg(feature = "mpi")]
pub mod distributed;
pub mod field;
pub mod fieldfile;
pub mod image;
pub mod lights;
pub mod maps;
pub mod memory;
pub mod metrics;
pub mod mitsuba;
pub mod primitive;
pub mod propagate;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod texture;
pub mod viewer;
