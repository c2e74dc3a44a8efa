//! Image comparison: RMSE and relMSE on linear radiance, mean LDR-FLIP on sRGB.
//!
//! This module owns the yardstick by which vlf's images are judged. It computes
//! exactly what `../shared/tools/fidelity.py` computes (RMSE and relMSE over all
//! pixels and channels, `relMSE = mean((ref - test)^2 / (ref^2 + 0.01))`, and
//! NVIDIA's LDR-FLIP on both images clamped to [0, 1] and sRGB-encoded), so
//! numbers from `vlf compare` and from the script can be quoted side by side.
//! It knows nothing of how the images were made.
//!
//! FLIP here goes through the `nv-flip` bindings, which take 8-bit sRGB: the
//! quantisation to 8 bits moves the mean FLIP by well under a percent
//! against the float input of the Python `flip-evaluator`.

use crate::image::{srgb_to_linear, Image};
use std::fmt;
use thiserror::Error;

/// The RMSE/relMSE denominator offset of fidelity.py: `ref^2 + 0.01`.
const RELMSE_EPSILON: f64 = 1e-2;

/// Why two images could not be compared.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MetricsError {
    /// The images differ in size.
    #[error(
        "size mismatch: reference is {ref_width}x{ref_height}, test is {test_width}x{test_height}"
    )]
    SizeMismatch {
        /// Width of the reference.
        ref_width: u32,
        /// Height of the reference.
        ref_height: u32,
        /// Width of the test image.
        test_width: u32,
        /// Height of the test image.
        test_height: u32,
    },
    /// An image holds NaN or infinite values.
    #[error("{which} image holds a non-finite value at pixel ({x}, {y})")]
    NonFinite {
        /// `"reference"` or `"test"`.
        which: &'static str,
        /// Column of the first bad pixel.
        x: u32,
        /// Row of the first bad pixel.
        y: u32,
    },
    /// An image has no pixels, or fewer pixels than its size says.
    #[error("{which} image is empty or malformed ({width}x{height} with {len} pixels)")]
    Malformed {
        /// `"reference"` or `"test"`.
        which: &'static str,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// Number of pixels actually held.
        len: usize,
    },
}

/// The three numbers by which a test image is judged against a reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Root mean squared error of linear radiance over all pixels and channels.
    pub rmse: f64,
    /// Relative MSE: `mean((ref - test)^2 / (ref^2 + 0.01))`.
    pub relmse: f64,
    /// Mean LDR-FLIP error (0 = identical, 1 = maximal) on clamped sRGB.
    pub flip: f64,
}

impl fmt::Display for Metrics {
    /// `rmse=0.01234 relmse=0.01234 flip=0.0123`, as fidelity.py prints it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "rmse={:.5} relmse={:.5} flip={:.4}",
            self.rmse, self.relmse, self.flip
        )
    }
}

/// Compares `test` with `reference`: RMSE, relMSE and mean LDR-FLIP.
///
/// Fails if the sizes differ (naming both) or either image holds a
/// non-finite value.
pub fn compare(reference: &Image, test: &Image) -> Result<Metrics, MetricsError> {
    check_pair(reference, test)?;
    let mut squared = 0.0f64;
    let mut relative = 0.0f64;
    for (r, t) in reference.pixels.iter().zip(&test.pixels) {
        for c in 0..3 {
            let (r, t) = (r[c] as f64, t[c] as f64);
            let d2 = (r - t) * (r - t);
            squared += d2;
            relative += d2 / (r * r + RELMSE_EPSILON);
        }
    }
    let n = (reference.pixels.len() * 3) as f64;
    let errors = flip_values(reference, test);
    let flip = errors.iter().map(|&e| e as f64).sum::<f64>() / errors.len() as f64;
    Ok(Metrics {
        rmse: (squared / n).sqrt(),
        relmse: relative / n,
        flip,
    })
}

/// The per-pixel FLIP error of `test` against `reference`, colour-mapped with
/// FLIP's magma map, as linear pixels ready for [`Image::save`].
pub fn flip_error_map(reference: &Image, test: &Image) -> Result<Image, MetricsError> {
    check_pair(reference, test)?;
    let errors = flip_values(reference, test);
    let lut = nv_flip::magma_lut().to_vec();
    let pixels = errors
        .iter()
        .map(|&e| {
            // FLIP's own mapping: round(e * 255) into the 256-entry LUT.
            let i = ((e.clamp(0.0, 1.0) * 255.0).round() as usize).min(255) * 3;
            glam::Vec3::new(
                srgb_to_linear(lut[i]),
                srgb_to_linear(lut[i + 1]),
                srgb_to_linear(lut[i + 2]),
            )
        })
        .collect();
    Ok(Image {
        width: reference.width,
        height: reference.height,
        pixels,
    })
}

/// Per-pixel LDR-FLIP values; both images must have passed [`check_pair`].
fn flip_values(reference: &Image, test: &Image) -> Vec<f32> {
    let to_flip =
        |img: &Image| nv_flip::FlipImageRgb8::with_data(img.width, img.height, &img.to_srgb8());
    nv_flip::flip(
        to_flip(reference),
        to_flip(test),
        nv_flip::DEFAULT_PIXELS_PER_DEGREE,
    )
    .to_vec()
}

fn check_pair(reference: &Image, test: &Image) -> Result<(), MetricsError> {
    for (which, img) in [("reference", reference), ("test", test)] {
        let expected = img.width as usize * img.height as usize;
        if expected == 0 || img.pixels.len() != expected {
            return Err(MetricsError::Malformed {
                which,
                width: img.width,
                height: img.height,
                len: img.pixels.len(),
            });
        }
    }
    if (reference.width, reference.height) != (test.width, test.height) {
        return Err(MetricsError::SizeMismatch {
            ref_width: reference.width,
            ref_height: reference.height,
            test_width: test.width,
            test_height: test.height,
        });
    }
    for (which, img) in [("reference", reference), ("test", test)] {
        if let Some(i) = img.pixels.iter().position(|p| !p.is_finite()) {
            return Err(MetricsError::NonFinite {
                which,
                x: (i % img.width as usize) as u32,
                y: (i / img.width as usize) as u32,
            });
        }
    }
    Ok(())
}
