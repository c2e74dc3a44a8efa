//! The viewer's controls: what the user can do ([`Control`]), one tick of
//! input ([`Input`]), the tuning of speeds and the resolution policy
//! ([`ViewerConfig`]), and how [`Viewer::update`] turns input into camera
//! motion and changed settings.

use super::{Camera, Viewer};
use crate::fieldfile::LightField;
use crate::render::Reconstruction;
use glam::{Vec2, Vec3};

/// What the user can do, independent of the physical keys bound to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Control {
    /// Move along the viewing direction (held).
    Forward,
    /// Move against the viewing direction (held).
    Back,
    /// Move to the left (held).
    Left,
    /// Move to the right (held).
    Right,
    /// Move along the starting view's up vector (held).
    Up,
    /// Move against the starting view's up vector (held).
    Down,
    /// Move [`ViewerConfig::fast_factor`] times faster while held.
    Fast,
    /// Turn left (held), at [`ViewerConfig::turn_speed`].
    TurnLeft,
    /// Turn right (held).
    TurnRight,
    /// Narrow the field of view: a longer focal length (pressed).
    ZoomIn,
    /// Widen the field of view (pressed).
    ZoomOut,
    /// Smaller lens aperture; below the smallest step it becomes a pinhole (pressed).
    ApertureDown,
    /// Larger lens aperture (pressed).
    ApertureUp,
    /// Focus nearer (pressed).
    FocusNearer,
    /// Focus farther (pressed).
    FocusFarther,
    /// Half a stop darker (pressed).
    ExposureDown,
    /// Half a stop brighter (pressed).
    ExposureUp,
    /// Cycle the reconstruction: nearest, interpolated, lens (pressed).
    CycleReconstruction,
    /// Save the current picture at full resolution (pressed).
    Screenshot,
    /// Go back to the current starting view (pressed).
    Reset,
    /// Start again from the field's next view (pressed).
    NextView,
    /// Show or hide the status line (pressed).
    ToggleOverlay,
    /// Close the viewer (pressed).
    Quit,
}

/// One tick of input.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Input {
    /// Seconds since the previous tick (clamped to [0, 0.25] by the viewer).
    pub dt: f32,
    /// Controls held down during this tick (movement).
    pub held: Vec<Control>,
    /// Controls pressed (or auto-repeated) during this tick (settings, actions).
    pub pressed: Vec<Control>,
    /// Mouse motion in window pixels while the look button is held (x right, y down).
    pub look: Vec2,
}

/// What the window should do after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Close the window.
    Quit,
}

/// Tuning of the controller and the resolution policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewerConfig {
    /// Movement speed in scene units per second.
    pub move_speed: f32,
    /// Speed multiplier while [`Control::Fast`] is held.
    pub fast_factor: f32,
    /// Mouse-look sensitivity in radians per pixel of drag.
    pub look_sensitivity: f32,
    /// Turning speed of the turn keys in radians per second.
    pub turn_speed: f32,
    /// Frames slower than this (seconds) while moving drop the resolution.
    pub frame_budget: f32,
    /// The largest reduction factor (1, 2, 4, ...).
    pub max_scale: u32,
    /// Seconds without motion after which the camera counts as still.
    pub settle_time: f32,
    /// The first non-zero aperture radius, in scene units.
    pub aperture_step: f32,
}

impl Default for ViewerConfig {
    fn default() -> Self {
        ViewerConfig {
            move_speed: 1.0,
            fast_factor: 4.0,
            look_sensitivity: 0.005,
            turn_speed: 1.5,
            frame_budget: 0.05,
            max_scale: 4,
            settle_time: 0.2,
            aperture_step: 0.01,
        }
    }
}

impl ViewerConfig {
    /// Speeds scaled to the size of `field`'s scene (its bounding sphere radius).
    pub fn for_field(field: &LightField) -> Self {
        let r = field.geometry.grid.radius;
        let r = if r.is_finite() && r > 0.0 { r } else { 1.0 };
        ViewerConfig {
            move_speed: 0.5 * r,
            aperture_step: 0.005 * r,
            ..ViewerConfig::default()
        }
    }
}

impl Viewer {
    /// Applies one tick of input.
    pub fn update(&mut self, input: &Input) -> Vec<Action> {
        let mut actions = Vec::new();
        let dt = if input.dt.is_finite() {
            input.dt.clamp(0.0, 0.25)
        } else {
            0.0
        };
        self.clock += dt as f64;
        let held = |c: Control| input.held.contains(&c);
        let axis = |plus: Control, minus: Control| (held(plus) as i32 - held(minus) as i32) as f32;
        let local = Vec3::new(
            axis(Control::Right, Control::Left),
            axis(Control::Up, Control::Down),
            axis(Control::Forward, Control::Back),
        );
        let turn_keys = axis(Control::TurnRight, Control::TurnLeft);
        let look = if input.look.is_finite() {
            input.look
        } else {
            Vec2::ZERO
        };
        let mut moved = false;
        if local != Vec3::ZERO && dt > 0.0 {
            let speed = self.config.move_speed
                * if held(Control::Fast) {
                    self.config.fast_factor
                } else {
                    1.0
                };
            self.camera.translate(local * (speed * dt));
            moved = true;
        }
        if look != Vec2::ZERO || (turn_keys != 0.0 && dt > 0.0) {
            let s = self.config.look_sensitivity;
            self.camera.turn(
                look.x * s + turn_keys * self.config.turn_speed * dt,
                -look.y * s,
            );
            moved = true;
        }
        if moved {
            self.last_motion = Some(self.clock);
        }
        for &c in &input.pressed {
            self.press(c, &mut actions);
        }
        actions
    }

    /// Applies one pressed control: a lens, exposure or reconstruction step,
    /// a reset of the camera, or an action for the window.
    fn press(&mut self, c: Control, actions: &mut Vec<Action>) {
        let lens = &mut self.camera.lens;
        match c {
            Control::ZoomIn => lens.fov_deg = (lens.fov_deg / 1.1).max(1.0),
            Control::ZoomOut => lens.fov_deg = (lens.fov_deg * 1.1).min(170.0),
            Control::ApertureUp => {
                lens.aperture_radius = if lens.aperture_radius < self.config.aperture_step {
                    self.config.aperture_step
                } else {
                    lens.aperture_radius * 1.5
                }
            }
            Control::ApertureDown => {
                let a = lens.aperture_radius / 1.5;
                lens.aperture_radius = if a < self.config.aperture_step * 0.999 {
                    0.0
                } else {
                    a
                };
            }
            Control::FocusNearer => lens.focus_distance = (lens.focus_distance / 1.1).max(1e-3),
            Control::FocusFarther => lens.focus_distance = (lens.focus_distance * 1.1).min(1e6),
            Control::ExposureDown => self.exposure = (self.exposure - 0.5).max(-20.0),
            Control::ExposureUp => self.exposure = (self.exposure + 0.5).min(20.0),
            Control::CycleReconstruction => {
                self.settings.reconstruction = match self.settings.reconstruction {
                    Reconstruction::Nearest => Reconstruction::Interpolated,
                    Reconstruction::Interpolated => Reconstruction::Lens,
                    Reconstruction::Lens => Reconstruction::Nearest,
                }
            }
            Control::Screenshot => self.screenshot_pending = true,
            Control::Reset => {
                let (w, h) = (lens.width, lens.height);
                self.camera = self.start.clone();
                self.camera.lens.width = w;
                self.camera.lens.height = h;
            }
            Control::NextView => {
                let (w, h) = (lens.width, lens.height);
                self.view_index = (self.view_index + 1) % self.views.len();
                self.start = Camera::from_view(&self.views[self.view_index]);
                self.start.lens.width = w;
                self.start.lens.height = h;
                self.camera = self.start.clone();
            }
            Control::ToggleOverlay => self.overlay = !self.overlay,
            Control::Quit => actions.push(Action::Quit),
            _ => return,
        }
        self.dirty = true;
    }
}
