//! Linear RGB images and their files: sRGB PNG, linear OpenEXR, written atomically.
//!
//! Owns pixel storage and encoding; knows nothing of how pixels were computed.

use crate::atomic_write::write_atomically;
use glam::Vec3;
use std::path::Path;
use thiserror::Error;

/// Errors reading or writing images.
#[derive(Debug, Error)]
pub enum ImageError {
    /// The file name has an extension vlf cannot write or read.
    #[error("{path}: unsupported image format (use .png or .exr)")]
    Format {
        /// The offending path.
        path: String,
    },
    /// Decoding or encoding failed.
    #[error("{path}: {message}")]
    Codec {
        /// The file.
        path: String,
        /// What the codec said.
        message: String,
    },
    /// An I/O failure.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// A linear-radiance RGB image, row-major from the top-left pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels of linear RGB.
    pub pixels: Vec<Vec3>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Image {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y`.
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// Multiplies every pixel by `2^ev`.
    pub fn exposed(&self, ev: f32) -> Image {
        let scale = 2f32.powf(ev);
        Image {
            width: self.width,
            height: self.height,
            pixels: self.pixels.iter().map(|p| *p * scale).collect(),
        }
    }

    /// 8-bit sRGB bytes (RGB, row-major), clamped to [0, 1].
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| {
                p.to_array()
                    .map(|c| (linear_to_srgb(c) * 255.0 + 0.5) as u8)
            })
            .collect()
    }

    /// Writes `.png` (sRGB, 8 bit) or `.exr` (linear, 32-bit float) by extension,
    /// through a temporary file renamed into place.
    pub fn save(&self, path: &Path) -> Result<(), ImageError> {
        let name = path.display().to_string();
        let ext = extension(path);
        let bytes = match ext.as_str() {
            "png" => {
                let mut out = Vec::new();
                let encoder = image::codecs::png::PngEncoder::new(&mut out);
                use image::ImageEncoder;
                encoder
                    .write_image(
                        &self.to_srgb8(),
                        self.width,
                        self.height,
                        image::ExtendedColorType::Rgb8,
                    )
                    .map_err(|e| ImageError::Codec {
                        path: name.clone(),
                        message: e.to_string(),
                    })?;
                out
            }
            "exr" => self.encode_exr().map_err(|message| ImageError::Codec {
                path: name.clone(),
                message,
            })?,
            _ => return Err(ImageError::Format { path: name }),
        };
        write_atomically(path, &bytes).map_err(|source| ImageError::Io { path: name, source })
    }

    fn encode_exr(&self) -> Result<Vec<u8>, String> {
        use exr::prelude::*;
        let (w, h) = (self.width as usize, self.height as usize);
        let pixels = &self.pixels;
        let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = pixels[pos.y() * w + pos.x()];
            (p.x, p.y, p.z)
        });
        let layer = Layer::new(
            (w, h),
            LayerAttributes::default(),
            Encoding::SMALL_LOSSLESS,
            channels,
        );
        let img = exr::image::Image::from_layer(layer);
        let mut cursor = std::io::Cursor::new(Vec::new());
        img.write()
            .to_buffered(&mut cursor)
            .map_err(|e| e.to_string())?;
        Ok(cursor.into_inner())
    }

    /// Reads a linear `.exr` or an sRGB `.png` (decoded to linear).
    pub fn load(path: &Path) -> Result<Image, ImageError> {
        let name = path.display().to_string();
        let codec = |message: String| ImageError::Codec {
            path: name.clone(),
            message,
        };
        match extension(path).as_str() {
            "exr" => {
                use exr::prelude::read_first_rgba_layer_from_file;
                let img = read_first_rgba_layer_from_file(
                    path,
                    |resolution, _| {
                        let (w, h) = (resolution.width(), resolution.height());
                        (w, h, vec![Vec3::ZERO; w * h])
                    },
                    |(w, _h, px): &mut (usize, usize, Vec<Vec3>),
                     pos,
                     (r, g, b, _a): (f32, f32, f32, f32)| {
                        px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
                    },
                )
                .map_err(|e| codec(e.to_string()))?;
                let (w, h, pixels) = img.layer_data.channel_data.pixels;
                Ok(self::Image {
                    width: w as u32,
                    height: h as u32,
                    pixels,
                })
            }
            "png" => {
                let img = image::open(path)
                    .map_err(|e| codec(e.to_string()))?
                    .to_rgb8();
                let (width, height) = img.dimensions();
                let pixels = img
                    .pixels()
                    .map(|p| {
                        Vec3::new(
                            srgb_to_linear(p[0]),
                            srgb_to_linear(p[1]),
                            srgb_to_linear(p[2]),
                        )
                    })
                    .collect();
                Ok(Image {
                    width,
                    height,
                    pixels,
                })
            }
            _ => Err(ImageError::Format { path: name }),
        }
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Luminance of linear sRGB (Rec. 709 weights).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// The sRGB transfer function of a linear value, clamped to [0, 1].
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = if c.is_finite() {
        c.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The linear value of an 8-bit sRGB code.
pub fn srgb_to_linear(code: u8) -> f32 {
    let c = code as f32 / 255.0;
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for code in [0u8, 1, 10, 100, 200, 255] {
            let back = (linear_to_srgb(srgb_to_linear(code)) * 255.0 + 0.5) as u8;
            assert_eq!(back, code);
        }
    }

    #[test]
    fn exr_and_png_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut img = Image::new(3, 2);
        img.pixels[4] = Vec3::new(0.25, 2.5, 0.0);
        let exr = dir.path().join("a.exr");
        img.save(&exr).unwrap();
        assert_eq!(Image::load(&exr).unwrap(), img);
        let png = dir.path().join("a.png");
        img.save(&png).unwrap();
        let back = Image::load(&png).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert!((back.get(1, 1).x - 0.25).abs() < 0.01 && back.get(1, 1).y == 1.0);
    }
}
