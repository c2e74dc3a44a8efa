//! The fly camera: eye, yaw and pitch about the starting view's up vector,
//! lens and film, and the [`View`] it makes at full or reduced size.

use crate::scene::View;
use glam::Vec3;

/// The largest pitch, just short of straight up or down.
const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

/// A fly camera: position, heading relative to a starting view, lens and film.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Turn to the right about [`Camera::world_up`], in radians, from the starting direction.
    pub yaw: f32,
    /// Turn upwards, in radians, within (-89°, 89°).
    pub pitch: f32,
    /// The starting viewing direction (unit, orthogonal to `world_up`).
    pub base_forward: Vec3,
    /// The up vector that yaw turns about and Up/Down move along.
    pub world_up: Vec3,
    /// The template view: name, field of view axis, lens and film size.
    pub lens: View,
}

impl Camera {
    /// A camera at `view`, looking the same way.
    pub fn from_view(view: &View) -> Camera {
        let up = if view.up.is_finite() && view.up.length() > 0.5 {
            view.up.normalize()
        } else {
            Vec3::Y
        };
        let mut forward = (view.forward - up * view.forward.dot(up)).normalize_or_zero();
        let mut pitch = 0.0;
        if forward == Vec3::ZERO {
            forward = up.any_orthonormal_vector();
        } else if view.forward.length() > 0.5 {
            pitch = view
                .forward
                .normalize()
                .dot(up)
                .clamp(-1.0, 1.0)
                .asin()
                .clamp(-MAX_PITCH, MAX_PITCH);
        }
        Camera {
            eye: view.origin,
            yaw: 0.0,
            pitch,
            base_forward: forward,
            world_up: up,
            lens: view.clone(),
        }
    }

    /// Unit vector to the right of the starting direction, in the horizontal plane.
    fn base_right(&self) -> Vec3 {
        self.base_forward.cross(self.world_up)
    }

    /// The unit viewing direction.
    pub fn forward(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        (self.base_forward * cy + self.base_right() * sy) * cp + self.world_up * sp
    }

    /// The unit vector to the right of the image.
    pub fn right(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        self.base_right() * cy - self.base_forward * sy
    }

    /// The unit up vector of the image.
    pub fn up(&self) -> Vec3 {
        self.right().cross(self.forward())
    }

    /// The view of this camera at full size divided by `scale` (at least 1 pixel).
    pub fn view(&self, scale: u32) -> View {
        let s = scale.max(1);
        let mut v = self.lens.clone();
        v.origin = self.eye;
        if self.yaw != 0.0 || self.pitch != 0.0 || self.lens.forward.dot(self.world_up).abs() > 1e-6
        {
            v.forward = self.forward();
            v.up = self.up();
        }
        v.width = self.lens.width.div_ceil(s).max(1);
        v.height = self.lens.height.div_ceil(s).max(1);
        v
    }

    /// Moves by `local` (x right, y up along `world_up`, z forward) scene units.
    pub fn translate(&mut self, local: Vec3) {
        self.eye += self.right() * local.x + self.world_up * local.y + self.forward() * local.z;
    }

    /// Turns right by `dyaw` and up by `dpitch` radians; pitch stays within ±89°.
    pub fn turn(&mut self, dyaw: f32, dpitch: f32) {
        if !(dyaw.is_finite() && dpitch.is_finite()) {
            return;
        }
        self.yaw = (self.yaw + dyaw).rem_euclid(std::f32::consts::TAU);
        self.pitch = (self.pitch + dpitch).clamp(-MAX_PITCH, MAX_PITCH);
    }
}
