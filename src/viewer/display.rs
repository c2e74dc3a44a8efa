//! Painting the window buffer: the latest frame upscaled, exposed and in
//! sRGB, and the status line drawn over it in an 8x8 font.

use super::Viewer;
use crate::image::linear_to_srgb;
use crate::render::Reconstruction;
use glam::Vec3;

/// The name of a reconstruction as the status line shows it.
pub fn reconstruction_name(r: Reconstruction) -> &'static str {
    match r {
        Reconstruction::Nearest => "nearest",
        Reconstruction::Interpolated => "interpolated",
        Reconstruction::Lens => "lens",
    }
}

impl Viewer {
    /// The status line: frame time, frames per second, then the settings.
    pub fn status_lines(&self) -> Vec<String> {
        let lens = &self.camera.lens;
        let (w, h) = self
            .latest
            .as_ref()
            .map_or((0, 0), |f| (f.request.view.width, f.request.view.height));
        let first = format!(
            "{:.1} ms {:.1} fps {}x{}{}",
            self.stats.last_seconds * 1e3,
            self.stats.fps(),
            w,
            h,
            if self.scale() > 1 {
                format!(" 1/{}", self.scale())
            } else {
                String::new()
            }
        );
        let second = format!(
            "{} fov {:.1} ap {:.3} focus {:.2} ev {:+.1}",
            reconstruction_name(self.settings.reconstruction),
            lens.fov_deg,
            lens.aperture_radius,
            lens.focus_distance,
            self.exposure
        );
        vec![first, second]
    }

    /// Paints the latest frame (upscaled to the window, exposed, sRGB) and the
    /// status line into `buffer`, `width() * height()` pixels of `0x00RRGGBB`.
    pub fn compose(&mut self, buffer: &mut Vec<u32>) {
        let (w, h) = (self.width() as usize, self.height() as usize);
        buffer.clear();
        buffer.resize(w * h, 0);
        if let Some(frame) = &self.latest {
            let img = &frame.image;
            let (iw, ih) = (img.width as usize, img.height as usize);
            if iw > 0 && ih > 0 {
                let lut = SrgbLut::new(self.exposure);
                let xs: Vec<usize> = (0..w).map(|x| (x * iw / w).min(iw - 1)).collect();
                for y in 0..h {
                    let sy = (y * ih / h).min(ih - 1);
                    let src = &img.pixels[sy * iw..(sy + 1) * iw];
                    let dst = &mut buffer[y * w..(y + 1) * w];
                    for (d, &sx) in dst.iter_mut().zip(&xs) {
                        *d = lut.pack(src[sx]);
                    }
                }
            }
        }
        if self.overlay {
            let lines = self.status_lines();
            let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
            draw_text_block(buffer, w, h, 2, 2, &lines);
        }
        self.dirty = false;
    }
}

/// A table from exposed linear radiance to 8-bit sRGB.
struct SrgbLut {
    scale: f32,
    table: Vec<u8>,
}

impl SrgbLut {
    const SIZE: usize = 4096;

    fn new(exposure: f32) -> SrgbLut {
        let table = (0..Self::SIZE)
            .map(|i| (linear_to_srgb(i as f32 / (Self::SIZE - 1) as f32) * 255.0 + 0.5) as u8)
            .collect();
        SrgbLut {
            scale: 2f32.powf(exposure) * (Self::SIZE - 1) as f32,
            table,
        }
    }

    fn channel(&self, c: f32) -> u32 {
        let v = c * self.scale;
        let i = if v.is_finite() {
            v.clamp(0.0, (Self::SIZE - 1) as f32) as usize
        } else {
            0
        };
        self.table[i] as u32
    }

    fn pack(&self, p: Vec3) -> u32 {
        (self.channel(p.x) << 16) | (self.channel(p.y) << 8) | self.channel(p.z)
    }
}

/// Draws `lines` of 8x8 text at (`x`, `y`) over a dark band, clipped to the buffer.
pub fn draw_text_block(
    buffer: &mut [u32],
    width: usize,
    height: usize,
    x: usize,
    y: usize,
    lines: &[&str],
) {
    if buffer.len() < width * height {
        return;
    }
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let (bw, bh) = (cols * 8 + 4, lines.len() * 10 + 2);
    for py in y..(y + bh).min(height) {
        for px in x..(x + bw).min(width) {
            let p = &mut buffer[py * width + px];
            *p = (*p >> 2) & 0x003f_3f3f;
        }
    }
    for (row, line) in lines.iter().enumerate() {
        for (col, ch) in line.chars().enumerate() {
            let code = ch as usize;
            let glyph = if code < 128 {
                font8x8::legacy::BASIC_LEGACY[code]
            } else {
                font8x8::legacy::BASIC_LEGACY[b'?' as usize]
            };
            let (gx, gy) = (x + 2 + col * 8, y + 2 + row * 10);
            for (gyo, bits) in glyph.iter().enumerate() {
                for gxo in 0..8 {
                    if bits & (1 << gxo) != 0 {
                        let (px, py) = (gx + gxo, gy + gyo);
                        if px < width && py < height {
                            buffer[py * width + px] = 0x00ff_ff80;
                        }
                    }
                }
            }
        }
    }
}
