//! Little-endian byte blocks of the field file's later sections (textures,
//! lights): written whole, read back never past their end, every number
//! checked finite.

use glam::Vec3;

/// Appends little-endian values to a byte block.
pub(super) struct Out(pub Vec<u8>);

impl Out {
    /// Appends a `u32`.
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    /// Appends `f32`s.
    pub fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// Reads little-endian values from the byte block of one section, never
/// past its end; errors name the section.
pub(super) struct In<'a> {
    bytes: &'a [u8],
    section: &'static str,
}

impl<'a> In<'a> {
    /// A reader of `section`'s `bytes`.
    pub fn new(bytes: &'a [u8], section: &'static str) -> Self {
        In { bytes, section }
    }

    /// The bytes not read yet.
    pub fn left(&self) -> usize {
        self.bytes.len()
    }

    /// Reads a `u32`.
    pub fn u32(&mut self) -> Result<u32, String> {
        let Some((head, rest)) = self.bytes.split_first_chunk::<4>() else {
            return Err(format!("{} section ends early", self.section));
        };
        self.bytes = rest;
        Ok(u32::from_le_bytes(*head))
    }

    /// Reads a finite `f32`.
    pub fn f32(&mut self) -> Result<f32, String> {
        let v = f32::from_bits(self.u32()?);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!(
                "{} section holds a non-finite number",
                self.section
            ))
        }
    }

    /// Reads three finite `f32`s.
    pub fn vec3(&mut self) -> Result<Vec3, String> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }

    /// A count of items of at least `each` bytes, bounded by the bytes left.
    pub fn count(&mut self, each: usize, what: &str) -> Result<usize, String> {
        let n = self.u32()? as usize;
        if n.saturating_mul(each) > self.bytes.len() {
            return Err(format!(
                "{} section states {n} {what}, more than its {} bytes hold",
                self.section,
                self.bytes.len()
            ));
        }
        Ok(n)
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), String> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{} section has {} bytes after its end",
                self.section,
                self.bytes.len()
            ))
        }
    }
}
