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

mod camera;
mod controls;
mod display;
mod frame;
pub mod path;
mod worker;

pub use camera::Camera;
pub use controls::{Action, Control, Input, ViewerConfig};
pub use display::{draw_text_block, reconstruction_name};
pub use frame::{render_request, Frame, FrameRequest, FrameStats, Showing, StatsLine};
pub use worker::RenderWorker;

use crate::image::Image;
use crate::render::RenderSettings;
use crate::scene::View;
use glam::Vec3;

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
}
