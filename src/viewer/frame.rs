//! Frames: the requests the viewer makes, the finished frames that answer
//! them, rendering one on the calling thread, and the frame-time statistics.

use crate::fieldfile::LightField;
use crate::image::Image;
use crate::render::{render, RenderSettings};
use crate::scene::View;
use std::time::Instant;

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
    /// Enters a frame's render time at reduction factor `scale`.
    pub(super) fn record(&mut self, seconds: f64, scale: u32) {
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
