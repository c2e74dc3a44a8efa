//! Frames: the requests the viewer makes, the finished frames that answer
//! them, rendering one on the calling thread, and the frame-time statistics
//! (with the once-a-second line of `vlf view --stats`).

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

/// The state of the viewer a [`StatsLine`] report describes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Showing {
    /// The window's size in pixels.
    pub window: (u32, u32),
    /// The size of the latest frame shown (smaller while moving, when frames
    /// are slow), or `None` before the first.
    pub frame: Option<(u32, u32)>,
    /// Whether the camera is moving.
    pub moving: bool,
}

/// The line `vlf view --stats` prints once a second: the frames finished in
/// that second, their mean render time and resolution, and whether the
/// camera moved.
#[derive(Debug, Clone, Default)]
pub struct StatsLine {
    /// The statistics at the last report, and when it was made (seconds).
    last: FrameStats,
    at: f64,
}

impl StatsLine {
    /// Starts counting at `now` (seconds, on any clock that only goes
    /// forward).
    pub fn new(stats: &FrameStats, now: f64) -> Self {
        StatsLine {
            last: *stats,
            at: now,
        }
    }

    /// The report at `now`, where a second or more passed since the last
    /// (then counting starts again), or `None`.
    pub fn report(&mut self, stats: &FrameStats, now: f64, showing: Showing) -> Option<String> {
        let wall = now - self.at;
        if wall < 1.0 {
            return None;
        }
        let frames = stats.frames - self.last.frames;
        let seconds: f64 = stats.seconds_by_scale.iter().sum::<f64>()
            - self.last.seconds_by_scale.iter().sum::<f64>();
        self.last = *stats;
        self.at = now;
        let (ww, wh) = showing.window;
        let size = match showing.frame {
            Some((w, h)) if (w, h) == (ww, wh) => format!("{w}x{h} (full resolution)"),
            Some((w, h)) => format!("{w}x{h} (reduced from {ww}x{wh})"),
            None => "no frame yet".to_string(),
        };
        let time = match frames {
            0 => "no frame finished".to_string(),
            _ => format!("{:.1} ms a frame", seconds / frames as f64 * 1e3),
        };
        let motion = if showing.moving { "moving" } else { "still" };
        Some(format!(
            "view: {:.1} frames/s ({frames} in {wall:.2} s), {time}, {size}, {motion}",
            frames as f64 / wall
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stats_line_counts_the_frames_of_each_second() {
        let mut stats = FrameStats::default();
        let mut line = StatsLine::new(&stats, 10.0);
        let showing = Showing {
            window: (1280, 720),
            frame: Some((640, 360)),
            moving: true,
        };
        assert_eq!(line.report(&stats, 10.5, showing), None, "within a second");
        for _ in 0..30 {
            stats.record(0.02, 2);
        }
        let report = line.report(&stats, 11.5, showing).expect("a second passed");
        assert_eq!(
            report,
            "view: 20.0 frames/s (30 in 1.50 s), 20.0 ms a frame, 640x360 (reduced from 1280x720), moving"
        );
        // The next second counts only its own frames.
        stats.record(0.05, 1);
        let still = Showing {
            frame: Some((1280, 720)),
            moving: false,
            ..showing
        };
        let report = line.report(&stats, 12.5, still).expect("another second");
        assert_eq!(
            report,
            "view: 1.0 frames/s (1 in 1.00 s), 50.0 ms a frame, 1280x720 (full resolution), still"
        );
        let none = line.report(&stats, 14.0, still).expect("a quiet second");
        assert!(
            none.contains("0.0 frames/s (0 in 1.50 s), no frame finished"),
            "{none}"
        );
    }
}
