//! `vlf walk`: renders a key-framed camera path to numbered PNG frames and,
//! when ffmpeg is installed, a video.
//!
//! Owns the command line, the frame files and the ffmpeg call; the path format,
//! its validation and interpolation are [`vlf::viewer::path`].

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use vlf::fieldfile::LightField;
use vlf::render::{render, Reconstruction, RenderSettings};
use vlf::scene::View;
use vlf::viewer::path::{CameraPath, PathError};

/// Options of `vlf walk`.
#[derive(clap::Args, Debug)]
pub struct WalkArgs {
    /// Field file written by `vlf build` or `vlf demo`.
    pub field: PathBuf,
    /// Camera path (JSON key frames; see docs/walkthrough.md).
    #[arg(long)]
    pub path: PathBuf,
    /// Output directory for frame_0000.png, frame_0001.png, ...
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also encode the frames into this video with ffmpeg (H.264, e.g. walk.mp4).
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// Frames per second (default: the path file's, else 30).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Frame width in pixels (default: the path file's, else the field's first view's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Frame height in pixels (default: the path file's, else the field's first view's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Image formation: nearest ray (paper), interpolated (default) or the paper's lens eye.
    #[arg(long, value_enum, default_value_t = Reconstruction::Interpolated)]
    pub reconstruction: Reconstruction,
    /// Samples per pixel (0: 1 for a pinhole, 16 for a thin lens).
    #[arg(long, default_value_t = 0)]
    pub spp: u32,
    /// Exposure in stops applied before writing.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Runs `vlf walk`.
pub fn run(args: &WalkArgs) -> Result<()> {
    crate::cli::set_threads(args.threads)?;
    check_options(args)?;
    check_path_file(&args.path)?;
    let field = super::render::load_field(&args.field, None)?;
    let first_view = field.views.first();
    let path = CameraPath::load(&args.path, first_view)?;
    let fps = args.fps.or(path.fps).unwrap_or(30.0);
    let (width, height) = film_size(args, &path, first_view);
    let times = path.frame_times(fps);
    if times.is_empty() {
        bail!(
            "{}: the path has no frames at {fps} frames/s",
            args.path.display()
        );
    }
    warn_without_ffmpeg(args);
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    let digits = (times.len().saturating_sub(1)).to_string().len().max(4);
    let settings = RenderSettings {
        reconstruction: args.reconstruction,
        samples: args.spp,
        ..RenderSettings::default()
    };
    println!(
        "path {}: {} key frames, {:.2} s, {} frames at {fps} frames/s, {width}x{height}, {:?}",
        args.path.display(),
        path.keys.len(),
        path.end() - path.start(),
        times.len(),
        settings.reconstruction
    );
    let start = Instant::now();
    let frames = Frames {
        field: &field,
        path: &path,
        settings: &settings,
        width,
        height,
        digits,
    };
    let frame_seconds = frames.render_all(&times, args)?;
    print_walk_summary(&frame_seconds, start.elapsed().as_secs_f64());
    println!("wrote {}", args.output.display());
    if let Some(video) = &args.video {
        encode_video(&args.output, digits, times.len(), fps, video)?;
    }
    Ok(())
}

/// Checks the options that need no file: frames per second, film size and exposure.
fn check_options(args: &WalkArgs) -> Result<()> {
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            bail!("--fps {fps} must lie in (0, 1000]");
        }
    }
    super::render::check_film_size(args.width, args.height)?;
    if !args.exposure.is_finite() {
        bail!("--exposure must be finite");
    }
    Ok(())
}

/// Catches unreadable or malformed path files before the (possibly large)
/// field is loaded; key frames are checked against the field's view later.
fn check_path_file(path: &Path) -> Result<()> {
    if let Err(e) = CameraPath::load(path, None) {
        if !matches!(e, PathError::KeyFrame { .. }) {
            return Err(e.into());
        }
    }
    Ok(())
}

/// The frame size: the command line's, else the path file's, else the
/// field's first view's, else 320x240.
fn film_size(args: &WalkArgs, path: &CameraPath, first_view: Option<&View>) -> (u32, u32) {
    let width = args
        .width
        .or(path.width)
        .or(first_view.map(|v| v.width))
        .unwrap_or(320);
    let height = args
        .height
        .or(path.height)
        .or(first_view.map(|v| v.height))
        .unwrap_or(240);
    (width, height)
}

/// Warns when a video is asked for but ffmpeg is missing (the frames are still made).
fn warn_without_ffmpeg(args: &WalkArgs) {
    let have_ffmpeg = args.video.is_some() && ffmpeg_found();
    if args.video.is_some() && !have_ffmpeg {
        eprintln!(
            "warning: ffmpeg not found, so no video will be made: install it (apt-get install ffmpeg); \
             rendering the PNG frames only"
        );
    }
}

/// What every frame of a walk shares: the field, the path, the settings,
/// the film size and the digits of the frame numbers.
struct Frames<'a> {
    field: &'a LightField,
    path: &'a CameraPath,
    settings: &'a RenderSettings,
    width: u32,
    height: u32,
    digits: usize,
}

impl Frames<'_> {
    /// Renders and writes the frame at each of `times` into `args.output`,
    /// printing a line for each; their render times in seconds.
    fn render_all(&self, times: &[f64], args: &WalkArgs) -> Result<Vec<f64>> {
        let digits = self.digits;
        let mut frame_seconds = Vec::with_capacity(times.len());
        for (i, &t) in times.iter().enumerate() {
            let view = self
                .path
                .sample(t)
                .view(&format!("frame{i}"), self.width, self.height);
            let begin = Instant::now();
            let image = render(self.field, &view, self.settings);
            let secs = begin.elapsed().as_secs_f64();
            frame_seconds.push(secs);
            let out = args.output.join(format!("frame_{i:0digits$}.png"));
            image.exposed(args.exposure).save(&out)?;
            println!(
                "frame {i:0digits$}  t = {t:7.3} s  {:8.2} ms  {}",
                secs * 1e3,
                out.display()
            );
        }
        Ok(frame_seconds)
    }
}

/// The frame times' summary `vlf walk` prints: their total, the wall time
/// with writing, and the mean, least and greatest frame time.
fn print_walk_summary(frame_seconds: &[f64], wall: f64) {
    let total: f64 = frame_seconds.iter().sum();
    let min = frame_seconds.iter().copied().fold(f64::INFINITY, f64::min);
    let max = frame_seconds.iter().copied().fold(0.0, f64::max);
    let mean = total / frame_seconds.len() as f64;
    println!(
        "rendered {} frames in {:.2} s (with writing {:.2} s): mean {:.2} ms, min {:.2} ms, max {:.2} ms ({:.1} frames/s)",
        frame_seconds.len(),
        total,
        wall,
        mean * 1e3,
        min * 1e3,
        max * 1e3,
        1.0 / mean.max(1e-9)
    );
}

/// Whether `ffmpeg -version` runs.
fn ffmpeg_found() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// Encodes the frames with ffmpeg, or says clearly why it cannot.
fn encode_video(dir: &Path, digits: usize, frames: usize, fps: f64, video: &Path) -> Result<()> {
    if !ffmpeg_found() {
        bail!(
            "ffmpeg not found: install it (apt-get install ffmpeg) or use the PNG frames in {}",
            dir.display()
        );
    }
    if let Some(parent) = video.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let pattern = dir.join(format!("frame_%0{digits}d.png"));
    let output = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(&pattern)
        .args(["-frames:v", &frames.to_string()])
        .args([
            "-vf",
            "scale=trunc(iw/2)*2:trunc(ih/2)*2",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(video)
        .output()
        .context("running ffmpeg")?;
    if !output.status.success() {
        bail!(
            "ffmpeg failed ({}) encoding {}: {}",
            output.status,
            video.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    println!("wrote {}", video.display());
    Ok(())
}
