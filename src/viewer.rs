//! Walkthroughs of a light field: the interactive viewer's camera controller and
//! frame loop, and camera paths for `vlf walk`.
//!
//! Owns everything of the viewer that does not need a window, so that it can be
//! driven by scripted input in tests:
//! - [`Camera`]: a fly camera (eye, yaw and pitch about the starting view's up
//!   vector, lens and film) that turns into a [`View`] at full or reduced size;
//! - [`Viewer`]: the frame-loop state machine. Input ([`Input`]: the controls
//!   held and pressed this tick, the mouse drag, the elapsed time) goes in;
//!   [`FrameRequest`]s come out when the picture is out of date, finished
//!   [`Frame`]s go back in, and [`Viewer::compose`] paints the latest frame,
//!   upscaled, exposed and with a status line, into a window buffer. While the
//!   camera moves and frames take longer than the budget, it asks for frames at
//!   half or quarter resolution; when the camera rests it asks for full size again;
//! - [`RenderWorker`]: a thread that renders requests so the window's input loop
//!   never waits for a frame;
//! - [`path`]: key-framed camera paths (JSON), validated and interpolated smoothly.
//!
//! The window itself (minifb) and the key map live in the binary (`vlf view`).

use crate::fieldfile::LightField;
use crate::image::{linear_to_srgb, Image};
use crate::render::{render, Reconstruction, RenderSettings};
use crate::scene::View;
use glam::{Vec2, Vec3};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

/// A frame the viewer wants rendered.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRequest {
    /// Sequence number.
    pub id: u64,
    /// The view, already at the reduced size.
    pub view: View,
    /// Render settings.
    pub settings: RenderSettings,
    /// Reduction factor of the view against the window (1 = full size).
    pub scale: u32,
}

/// A finished frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The request it answers.
    pub request: FrameRequest,
    /// Linear radiance, `request.view.width x request.view.height`.
    pub image: Image,
    /// Seconds the render took.
    pub seconds: f64,
}

/// Renders `request` now, on the calling thread, and times it.
pub fn render_request(field: &LightField, request: &FrameRequest) -> Frame {
    let start = Instant::now();
    let image = render(field, &request.view, &request.settings);
    Frame {
        request: request.clone(),
        image,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Frame-time statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameStats {
    /// Frames finished.
    pub frames: u64,
    /// Render time of the latest frame, seconds.
    pub last_seconds: f64,
    /// Running average of recent render times, seconds.
    pub average_seconds: f64,
    /// Frames finished at each reduction factor 1, 2, 4, 8 and beyond.
    pub frames_by_scale: [u64; 4],
    /// Total render seconds at each reduction factor.
    pub seconds_by_scale: [f64; 4],
}

impl FrameStats {
    fn record(&mut self, seconds: f64, scale: u32) {
        self.frames += 1;
        self.last_seconds = seconds;
        self.average_seconds = if self.frames == 1 {
            seconds
        } else {
            0.8 * self.average_seconds + 0.2 * seconds
        };
        let slot = (scale.max(1).trailing_zeros() as usize).min(3);
        self.frames_by_scale[slot] += 1;
        self.seconds_by_scale[slot] += seconds;
    }

    /// Frames per second the renderer sustains at the recent frame times.
    pub fn fps(&self) -> f64 {
        if self.average_seconds > 0.0 {
            1.0 / self.average_seconds
        } else {
            0.0
        }
    }
}

/// The name of a reconstruction as the status line shows it.
pub fn reconstruction_name(r: Reconstruction) -> &'static str {
    match r {
        Reconstruction::Nearest => "nearest",
        Reconstruction::Interpolated => "interpolated",
        Reconstruction::Lens => "lens",
    }
}

/// The viewer's frame loop, without a window.
#[derive(Debug)]
pub struct Viewer {
    /// Tuning.
    pub config: ViewerConfig,
    /// The camera now.
    pub camera: Camera,
    /// Render settings now.
    pub settings: RenderSettings,
    /// Exposure in stops, applied when the frame is shown or saved.
    pub exposure: f32,
    /// Whether the status line is drawn.
    pub overlay: bool,
    /// Statistics of the finished frames.
    pub stats: FrameStats,
    views: Vec<View>,
    view_index: usize,
    start: Camera,
    clock: f64,
    last_motion: Option<f64>,
    motion_scale: u32,
    next_id: u64,
    in_flight: Option<u64>,
    submitted: Option<(View, RenderSettings)>,
    latest: Option<Frame>,
    screenshot_pending: bool,
    dirty: bool,
}

impl Viewer {
    /// A viewer starting at `views[index]` (the window's size is the view's film).
    ///
    /// `views` must not be empty; an out-of-range index starts at the first view.
    pub fn new(
        views: Vec<View>,
        index: usize,
        settings: RenderSettings,
        config: ViewerConfig,
    ) -> Viewer {
        let views = if views.is_empty() {
            vec![View::look_at(
                "default",
                Vec3::new(0.0, 0.0, 3.0),
                Vec3::ZERO,
                Vec3::Y,
                40.0,
                320,
                240,
            )]
        } else {
            views
        };
        let index = if index < views.len() { index } else { 0 };
        let start = Camera::from_view(&views[index]);
        Viewer {
            config,
            camera: start.clone(),
            settings,
            exposure: 0.0,
            overlay: true,
            stats: FrameStats::default(),
            views,
            view_index: index,
            start,
            clock: 0.0,
            last_motion: None,
            motion_scale: 1,
            next_id: 0,
            in_flight: None,
            submitted: None,
            latest: None,
            screenshot_pending: false,
            dirty: true,
        }
    }

    /// Window width in pixels.
    pub fn width(&self) -> u32 {
        self.camera.lens.width
    }

    /// Window height in pixels.
    pub fn height(&self) -> u32 {
        self.camera.lens.height
    }

    /// Seconds of input processed so far.
    pub fn clock(&self) -> f64 {
        self.clock
    }

    /// Whether the camera moved within the last [`ViewerConfig::settle_time`] seconds.
    pub fn is_moving(&self) -> bool {
        match self.last_motion {
            Some(t) => self.clock - t < self.config.settle_time as f64,
            None => false,
        }
    }

    /// The reduction factor frames are requested at now (1 = full size).
    pub fn scale(&self) -> u32 {
        if self.is_moving() && !self.screenshot_pending {
            self.motion_scale
        } else {
            1
        }
    }

    /// The latest finished frame, if any.
    pub fn latest(&self) -> Option<&Frame> {
        self.latest.as_ref()
    }

    /// Whether a frame is being rendered.
    pub fn in_flight(&self) -> bool {
        self.in_flight.is_some()
    }

    /// Whether the window buffer needs painting again.
    pub fn needs_redraw(&self) -> bool {
        self.dirty
    }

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

    /// The next frame to render, when none is in flight and the latest one
    /// requested is out of date.
    pub fn next_request(&mut self) -> Option<FrameRequest> {
        if self.in_flight.is_some() {
            return None;
        }
        let scale = self.scale();
        let view = self.camera.view(scale);
        let wanted = (view, self.settings);
        if self.submitted.as_ref() == Some(&wanted) {
            return None;
        }
        let id = self.next_id;
        self.next_id += 1;
        self.in_flight = Some(id);
        self.submitted = Some(wanted.clone());
        Some(FrameRequest {
            id,
            view: wanted.0,
            settings: wanted.1,
            scale,
        })
    }

    /// Takes a finished frame: it becomes the picture shown, its time enters
    /// the statistics and the resolution policy.
    pub fn frame_done(&mut self, frame: Frame) {
        if self.in_flight == Some(frame.request.id) {
            self.in_flight = None;
        }
        self.stats.record(frame.seconds, frame.request.scale);
        if self.is_moving() && frame.request.scale == self.motion_scale {
            let budget = self.config.frame_budget as f64;
            let max_scale = self.config.max_scale.max(1);
            if frame.seconds > budget && self.motion_scale < max_scale {
                self.motion_scale = (self.motion_scale * 2).min(max_scale);
            } else if self.motion_scale > 1 && frame.seconds * 4.0 * 1.5 < budget {
                self.motion_scale /= 2;
            }
        }
        self.latest = Some(frame);
        self.dirty = true;
    }

    /// Forgets the frame in flight (its worker went away), so a new one can be requested.
    pub fn frame_lost(&mut self) {
        self.in_flight = None;
        self.submitted = None;
    }

    /// The screenshot asked for, once the full-size frame of the current camera
    /// and settings is in: linear radiance with the exposure applied.
    pub fn take_screenshot(&mut self) -> Option<Image> {
        if !self.screenshot_pending {
            return None;
        }
        let frame = self.latest.as_ref()?;
        if frame.request.scale != 1
            || frame.request.view != self.camera.view(1)
            || frame.request.settings != self.settings
        {
            return None;
        }
        self.screenshot_pending = false;
        Some(frame.image.exposed(self.exposure))
    }

    /// Whether a screenshot waits for its frame.
    pub fn screenshot_pending(&self) -> bool {
        self.screenshot_pending
    }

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

/// A thread that renders [`FrameRequest`]s of one field, one at a time.
pub struct RenderWorker {
    requests: Option<Sender<FrameRequest>>,
    frames: Receiver<Frame>,
    handle: Option<JoinHandle<()>>,
}

impl RenderWorker {
    /// Starts the thread.
    pub fn spawn(field: Arc<LightField>) -> std::io::Result<RenderWorker> {
        let (req_tx, req_rx) = channel::<FrameRequest>();
        let (frame_tx, frame_rx) = channel::<Frame>();
        let handle = std::thread::Builder::new()
            .name("vlf-render".into())
            .spawn(move || {
                while let Ok(mut request) = req_rx.recv() {
                    // Only the newest request matters.
                    while let Ok(newer) = req_rx.try_recv() {
                        request = newer;
                    }
                    if frame_tx.send(render_request(&field, &request)).is_err() {
                        break;
                    }
                }
            })?;
        Ok(RenderWorker {
            requests: Some(req_tx),
            frames: frame_rx,
            handle: Some(handle),
        })
    }

    /// Queues a request; returns at once. False if the thread has stopped.
    pub fn submit(&self, request: FrameRequest) -> bool {
        self.requests
            .as_ref()
            .is_some_and(|tx| tx.send(request).is_ok())
    }

    /// A finished frame, if one is ready. `Err(())` if the thread has stopped.
    #[allow(clippy::result_unit_err)]
    pub fn try_recv(&self) -> Result<Option<Frame>, ()> {
        match self.frames.try_recv() {
            Ok(f) => Ok(Some(f)),
            Err(std::sync::mpsc::TryRecvError::Empty) => Ok(None),
            Err(std::sync::mpsc::TryRecvError::Disconnected) => Err(()),
        }
    }

    /// Waits up to `timeout` for a finished frame.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Frame> {
        self.frames.recv_timeout(timeout).ok()
    }
}

impl Drop for RenderWorker {
    fn drop(&mut self) {
        self.requests = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

pub mod path;
