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
    if let Some(fps) = args.fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            bail!("--fps {fps} must lie in (0, 1000]");
        }
    }
    for (name, value) in [("--width", args.width), ("--height", args.height)] {
        if let Some(v) = value {
            if v == 0 || v > 16384 {
                bail!("{name} {v} must lie in 1..=16384");
            }
        }
    }
    if !args.exposure.is_finite() {
        bail!("--exposure must be finite");
    }
    // Catch unreadable or malformed path files before the (possibly large) field
    // is loaded; key frames are checked against the field's view below.
    if let Err(e) = CameraPath::load(&args.path, None) {
        if !matches!(e, PathError::KeyFrame { .. }) {
            return Err(e.into());
        }
    }
    let field = LightField::load(&args.field)?;
    let first_view = field.views.first();
    let path = CameraPath::load(&args.path, first_view)?;
    let fps = args.fps.or(path.fps).unwrap_or(30.0);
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
    let times = path.frame_times(fps);
    if times.is_empty() {
        bail!(
            "{}: the path has no frames at {fps} frames/s",
            args.path.display()
        );
    }
    let have_ffmpeg = args.video.is_some() && ffmpeg_found();
    if args.video.is_some() && !have_ffmpeg {
        eprintln!(
            "warning: ffmpeg not found, so no video will be made: install it (apt-get install ffmpeg); \
             rendering the PNG frames only"
        );
    }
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
    let mut frame_seconds = Vec::with_capacity(times.len());
    for (i, &t) in times.iter().enumerate() {
        let view = path.sample(t).view(&format!("frame{i}"), width, height);
        let begin = Instant::now();
        let image = render(&field, &view, &settings);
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
    print_walk_summary(&frame_seconds, start.elapsed().as_secs_f64());
    println!("wrote {}", args.output.display());
    if let Some(video) = &args.video {
        encode_video(&args.output, digits, times.len(), fps, video)?;
    }
    Ok(())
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
