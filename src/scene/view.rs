//! A camera: pinhole or thin lens, its frame, field of view and film, and
//! the rays it sends through a pixel.

use glam::Vec3;

/// Which image axis the field of view is measured along (Mitsuba's `fov_axis`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FovAxis {
    /// Horizontal (Mitsuba's default).
    #[default]
    X,
    /// Vertical.
    Y,
    /// Diagonal.
    Diagonal,
    /// The smaller of the two image axes.
    Smaller,
    /// The larger of the two image axes.
    Larger,
}

/// A named camera: position, orientation, lens and film.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Name (the sensor's `id`, or `view0`, `view1`, ...).
    pub name: String,
    /// Eye position (centre of the lens).
    pub origin: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    /// Unit up vector, orthogonal to `forward`.
    pub up: Vec3,
    /// Field of view in degrees along `fov_axis`.
    pub fov_deg: f32,
    /// Axis along which `fov_deg` is measured.
    pub fov_axis: FovAxis,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Thin-lens aperture radius (0 = pinhole).
    pub aperture_radius: f32,
    /// Distance to the plane in focus, along `forward`.
    pub focus_distance: f32,
}

/// Camera rays of a [`View`] (see [`View::rays`]).
#[derive(Debug, Clone, Copy)]
pub struct CameraRays<'a> {
    pub(super) view: &'a View,
    pub(super) right: Vec3,
    pub(super) tan_x: f32,
    pub(super) tan_y: f32,
}

impl CameraRays<'_> {
    /// As [`View::direction_through`].
    #[inline]
    pub fn direction_through(&self, x: f32, y: f32) -> Vec3 {
        let v = self.view;
        let ndc_x = 2.0 * x / v.width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * y / v.height as f32;
        (v.forward + self.right * (ndc_x * self.tan_x) + v.up * (ndc_y * self.tan_y)).normalize()
    }

    /// As [`View::ray`].
    #[inline]
    pub fn ray(&self, x: f32, y: f32, lens: glam::Vec2) -> (Vec3, Vec3) {
        let v = self.view;
        let d = self.direction_through(x, y);
        if v.aperture_radius <= 0.0 {
            return (v.origin, d);
        }
        let focus = v.origin + d * (v.focus_distance / d.dot(v.forward));
        let o = v.origin + (self.right * lens.x + v.up * lens.y) * v.aperture_radius;
        (o, (focus - o).normalize())
    }
}

impl View {
    /// A pinhole view looking from `origin` at `target` (Mitsuba's `lookat`).
    pub fn look_at(
        name: &str,
        origin: Vec3,
        target: Vec3,
        up: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
    ) -> Self {
        let (forward, distance) = direction_and_length(target - origin);
        let (up, _) = direction_and_length(up - forward * up.dot(forward));
        View {
            name: name.to_string(),
            origin,
            forward,
            up,
            fov_deg,
            fov_axis: FovAxis::X,
            width,
            height,
            aperture_radius: 0.0,
            focus_distance: distance,
        }
    }

    /// Unit vector towards the right of the image.
    pub fn right(&self) -> Vec3 {
        self.forward.cross(self.up)
    }

    /// Tangents of the half field of view along the image x and y axes.
    pub fn tan_half_fov(&self) -> (f32, f32) {
        let aspect = self.width as f32 / self.height as f32;
        let t = (self.fov_deg.to_radians() * 0.5).tan();
        match self.fov_axis {
            FovAxis::X => (t, t / aspect),
            FovAxis::Y => (t * aspect, t),
            FovAxis::Diagonal => {
                let d = (aspect * aspect + 1.0).sqrt();
                (t * aspect / d, t / d)
            }
            FovAxis::Smaller => {
                if aspect >= 1.0 {
                    (t * aspect, t)
                } else {
                    (t, t / aspect)
                }
            }
            FovAxis::Larger => {
                if aspect >= 1.0 {
                    (t, t / aspect)
                } else {
                    (t * aspect, t)
                }
            }
        }
    }

    /// The direction through image position `(x, y)` in pixels (0,0 = top left corner).
    pub fn direction_through(&self, x: f32, y: f32) -> Vec3 {
        self.rays().direction_through(x, y)
    }

    /// A ray through pixel position `(x, y)` and lens sample `lens` in the unit disk.
    ///
    /// Follows Mitsuba's thin lens: the focus plane lies at `focus_distance`
    /// along `forward`; with `aperture_radius == 0` this is a pinhole.
    pub fn ray(&self, x: f32, y: f32, lens: glam::Vec2) -> (Vec3, Vec3) {
        self.rays().ray(x, y, lens)
    }

    /// The view's camera rays with the per-view terms worked out once, for
    /// forming many rays (a frame's).
    pub fn rays(&self) -> CameraRays<'_> {
        let (tan_x, tan_y) = self.tan_half_fov();
        CameraRays {
            view: self,
            right: self.right(),
            tan_x,
            tan_y,
        }
    }

    /// Checks the view (finite unit orientation, field of view, image size,
    /// aperture and focus), saying what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if !(self.origin.is_finite() && self.forward.is_finite() && self.up.is_finite()) {
            return Err("position or orientation is not finite".into());
        }
        if (self.forward.length() - 1.0).abs() > 1e-3 || (self.up.length() - 1.0).abs() > 1e-3 {
            return Err(
                "viewing direction and up vector must be unit length and not parallel".into(),
            );
        }
        if self.forward.dot(self.up).abs() > 1e-3 {
            return Err("up vector is not orthogonal to the viewing direction".into());
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Err(format!(
                "field of view {} must lie in (0, 180) degrees",
                self.fov_deg
            ));
        }
        if self.width == 0 || self.height == 0 || self.width > 16384 || self.height > 16384 {
            return Err(format!(
                "image size {}x{} must be 1..=16384 on each side",
                self.width, self.height
            ));
        }
        if !(self.aperture_radius.is_finite() && self.aperture_radius >= 0.0) {
            return Err(format!(
                "aperture radius {} must be >= 0",
                self.aperture_radius
            ));
        }
        if !(self.focus_distance.is_finite() && self.focus_distance > 0.0) {
            return Err(format!(
                "focus distance {} must be > 0",
                self.focus_distance
            ));
        }
        Ok(())
    }
}

/// `v`'s unit direction (zero for a zero vector) and length, scaled first
/// so that a vector of 1e20 or more (whose squared length is infinite in
/// f32) has them too.
fn direction_and_length(v: Vec3) -> (Vec3, f32) {
    let scale = v.abs().max_element();
    if !(scale > 0.0 && scale.is_finite()) {
        return (Vec3::ZERO, if scale.is_finite() { 0.0 } else { scale });
    }
    let scaled = v / scale;
    let length = scaled.length();
    (scaled / length, length * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_far_eye_still_has_a_direction_and_a_distance() {
        let far = View::look_at(
            "far",
            Vec3::new(1e30, 0.0, 0.0),
            Vec3::ZERO,
            Vec3::Y,
            40.0,
            8,
            8,
        );
        assert!(
            (far.forward - Vec3::NEG_X).length() < 1e-6,
            "{:?}",
            far.forward
        );
        assert!((far.up - Vec3::Y).length() < 1e-6, "{:?}", far.up);
        assert!((far.focus_distance / 1e30 - 1.0).abs() < 1e-6);
        let (zero, length) = direction_and_length(Vec3::ZERO);
        assert_eq!((zero, length), (Vec3::ZERO, 0.0));
        let (d, l) = direction_and_length(Vec3::new(3.0, 4.0, 0.0));
        assert!((d - Vec3::new(0.6, 0.8, 0.0)).length() < 1e-6 && (l - 5.0).abs() < 1e-6);
    }
}
