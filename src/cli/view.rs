//! `vlf view`: the interactive walkthrough window.
//!
//! Owns the window (minifb, X11 or Wayland, no GPU), the key and mouse bindings
//! and the screenshot files. The frame loop itself ([`vlf::viewer::Viewer`]) and
//! the render thread ([`vlf::viewer::RenderWorker`]) live in the library: this
//! loop only polls input, hands requests to the worker, takes finished frames
//! and shows the latest one, so input never waits for a render.

use anyhow::{anyhow, bail, Context, Result};
use minifb::{Key, KeyRepeat, MouseButton, MouseMode, Window, WindowOptions};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use vlf::fieldfile::LightField;
use vlf::render::{Reconstruction, RenderSettings};
use vlf::viewer::{Action, Control, Input, RenderWorker, Showing, StatsLine, Viewer, ViewerConfig};

/// Options of `vlf view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// Field file written by `vlf build` or `vlf demo`.
    pub field: PathBuf,
    /// Start at this view of the field, by name or index (default: the first).
    #[arg(long)]
    pub view: Option<String>,
    /// Window width in pixels (default: the view's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Window height in pixels (default: the view's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Initial image formation (R cycles it).
    #[arg(long, value_enum, default_value_t = Reconstruction::Interpolated)]
    pub reconstruction: Reconstruction,
    /// Samples per pixel (0: 1 for a pinhole, 16 for a thin lens).
    #[arg(long, default_value_t = 0)]
    pub spp: u32,
    /// Initial exposure in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
    /// Frame-time budget in milliseconds: slower frames while moving drop the resolution.
    #[arg(long, default_value_t = 50.0)]
    pub budget_ms: f32,
    /// Movement speed in scene units per second (default: half the scene's bounding radius).
    #[arg(long)]
    pub speed: Option<f32>,
    /// Directory for screenshots (P or F12).
    #[arg(long, default_value = ".")]
    pub screenshot_dir: PathBuf,
    /// Close the window after this many seconds (for scripts), printing the frame statistics.
    #[arg(long)]
    pub quit_after: Option<f32>,
    /// Print a line to stderr once a second: frames shown per second, their
    /// render time and resolution, and whether the camera is moving.
    #[arg(long)]
    pub stats: bool,
    /// Worker threads for rendering (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The key bindings: physical keys, the control they drive, and help text.
pub const BINDINGS: &[(&[Key], Control)] = &[
    (&[Key::W, Key::Up], Control::Forward),
    (&[Key::S, Key::Down], Control::Back),
    (&[Key::A, Key::Left], Control::Left),
    (&[Key::D, Key::Right], Control::Right),
    (&[Key::E, Key::PageUp], Control::Up),
    (&[Key::Q, Key::PageDown], Control::Down),
    (&[Key::LeftShift, Key::RightShift], Control::Fast),
    (&[Key::J], Control::TurnLeft),
    (&[Key::L], Control::TurnRight),
    (&[Key::Z], Control::ZoomIn),
    (&[Key::X], Control::ZoomOut),
    (&[Key::C], Control::ApertureDown),
    (&[Key::V], Control::ApertureUp),
    (&[Key::F], Control::FocusNearer),
    (&[Key::G], Control::FocusFarther),
    (&[Key::Minus, Key::NumPadMinus], Control::ExposureDown),
    (&[Key::Equal, Key::NumPadPlus], Control::ExposureUp),
    (&[Key::R], Control::CycleReconstruction),
    (&[Key::P, Key::F12], Control::Screenshot),
    (&[Key::Home, Key::Backspace], Control::Reset),
    (&[Key::Tab], Control::NextView),
    (&[Key::H, Key::F1], Control::ToggleOverlay),
    (&[Key::Escape], Control::Quit),
];

/// Controls that repeat while their key is held.
fn repeats(c: Control) -> bool {
    matches!(
        c,
        Control::ZoomIn
            | Control::ZoomOut
            | Control::ApertureDown
            | Control::ApertureUp
            | Control::FocusNearer
            | Control::FocusFarther
            | Control::ExposureDown
            | Control::ExposureUp
    )
}

fn controls_of(keys: &[Key]) -> Vec<Control> {
    let mut out = Vec::new();
    for (bound, control) in BINDINGS {
        if keys.iter().any(|k| bound.contains(k)) && !out.contains(control) {
            out.push(*control);
        }
    }
    out
}

/// Checks `vlf view`'s numeric arguments, and starts `--threads` threads.
fn check_args(args: &ViewArgs) -> Result<()> {
    crate::cli::set_threads(args.threads)?;
    if !(args.budget_ms.is_finite() && args.budget_ms > 0.0) {
        bail!("--budget-ms {} must be > 0", args.budget_ms);
    }
    if let Some(s) = args.speed {
        if !(s.is_finite() && s > 0.0) {
            bail!("--speed {s} must be > 0");
        }
    }
    if let Some(q) = args.quit_after {
        if !(q.is_finite() && q >= 0.0) {
            bail!("--quit-after {q} must be >= 0");
        }
    }
    for (name, value) in [("--width", args.width), ("--height", args.height)] {
        if let Some(v) = value {
            if v == 0 || v > 8192 {
                bail!("{name} {v} must lie in 1..=8192");
            }
        }
    }
    Ok(())
}

/// The index of the view `name` (a view's name or its index; `None`: the
/// first) among `views` of the field file `field`.
fn view_index(views: &[vlf::scene::View], name: Option<&str>, field: &Path) -> Result<usize> {
    Ok(match name {
        None => 0,
        Some(name) => views
            .iter()
            .position(|v| v.name == name)
            .or_else(|| name.parse::<usize>().ok().filter(|&i| i < views.len()))
            .ok_or_else(|| {
                let names: Vec<String> = views
                    .iter()
                    .enumerate()
                    .map(|(i, v)| format!("{i}: {}", v.name))
                    .collect();
                anyhow!(
                    "no view '{name}' in {} (views: {})",
                    field.display(),
                    names.join(", ")
                )
            })?,
    })
}

/// The window's input since the last frame, `dt` seconds ago: the controls
/// held and pressed (those that repeat, with the keyboard's repeat), and
/// the look from a drag with the left button (`last_mouse` where it was).
fn window_input(window: &Window, dt: f32, last_mouse: &mut Option<(f32, f32)>) -> Input {
    let held = controls_of(&window.get_keys());
    let mut pressed: Vec<Control> = controls_of(&window.get_keys_pressed(KeyRepeat::Yes))
        .into_iter()
        .filter(|c| repeats(*c))
        .collect();
    pressed.extend(
        controls_of(&window.get_keys_pressed(KeyRepeat::No))
            .into_iter()
            .filter(|c| !repeats(*c)),
    );
    let mut look = glam::Vec2::ZERO;
    let mouse = window.get_mouse_pos(MouseMode::Pass);
    if window.get_mouse_down(MouseButton::Left) {
        if let (Some((x0, y0)), Some((x1, y1))) = (*last_mouse, mouse) {
            look = glam::Vec2::new(x1 - x0, y1 - y0);
        }
        *last_mouse = mouse;
    } else {
        *last_mouse = None;
    }
    Input {
        dt,
        held,
        pressed,
        look,
    }
}

/// Runs `vlf view`.
pub fn run(args: &ViewArgs) -> Result<()> {
    require_display()?;
    check_args(args)?;
    let field = Arc::new(super::render::load_field(&args.field, None)?);
    let mut viewer = viewer_for(args, &field)?;
    let (w, h) = (viewer.width() as usize, viewer.height() as usize);
    let mut window = open_window(args, w, h)?;
    let worker = RenderWorker::spawn(field.clone()).context("starting the render thread")?;
    eprintln!(
        "vlf view: {}x{}; WASD/arrows move, drag with the left mouse button to look, Q/E down/up, \
         Z/X zoom, C/V aperture, F/G focus, -/= exposure, R reconstruction, P screenshot, Esc quits",
        w, h
    );

    let started = Instant::now();
    let mut last = Instant::now();
    let mut last_mouse: Option<(f32, f32)> = None;
    let mut buffer = Vec::new();
    let mut shots = 0u32;
    let mut stats_line = StatsLine::new(&viewer.stats, 0.0);
    while window.is_open() {
        let now = Instant::now();
        let dt = (now - last).as_secs_f32();
        last = now;
        let input = window_input(&window, dt, &mut last_mouse);
        let actions = viewer.update(&input);
        let timed_out = args
            .quit_after
            .is_some_and(|q| started.elapsed().as_secs_f32() >= q);
        if actions.contains(&Action::Quit) || timed_out {
            break;
        }
        exchange_frames(&worker, &mut viewer)?;
        // A subfield read on first use that failed leaves a hole in the
        // frame: stop, naming the file and the subfield.
        super::render::check_read(&field)?;
        if args.stats {
            report_stats(&mut stats_line, &viewer, started.elapsed().as_secs_f64());
        }
        if let Some(image) = viewer.take_screenshot() {
            save_screenshot(&image, &args.screenshot_dir, &mut shots);
        }
        if viewer.needs_redraw() {
            viewer.compose(&mut buffer);
            window
                .update_with_buffer(&buffer, w, h)
                .map_err(|e| anyhow!("cannot draw into the window: {e}"))?;
        } else {
            window.update();
        }
    }
    drop(worker);
    print_summary(&viewer, started.elapsed());
    Ok(())
}

/// Prints `vlf view --stats`' line when a second has passed since the last.
fn report_stats(line: &mut StatsLine, viewer: &Viewer, now: f64) {
    let showing = Showing {
        window: (viewer.width(), viewer.height()),
        frame: viewer
            .latest()
            .map(|f| (f.request.view.width, f.request.view.height)),
        moving: viewer.is_moving(),
    };
    if let Some(report) = line.report(&viewer.stats, now, showing) {
        eprintln!("{report}");
    }
}

/// Refuses to start without a display server to open a window on.
fn require_display() -> Result<()> {
    let set = |name: &str| std::env::var_os(name).is_some_and(|v| !v.is_empty());
    if !set("DISPLAY") && !set("WAYLAND_DISPLAY") {
        bail!(
            "no display: neither DISPLAY nor WAYLAND_DISPLAY is set. Run `vlf view` in an X11 or Wayland \
             session, under Xvfb (scripts/viewer-xvfb.sh), or render without a window with `vlf render` / `vlf walk`"
        );
    }
    Ok(())
}

/// The viewer's state for `field` as the arguments set it up: the field's
/// views at the asked size, the starting view, speed, budget and exposure.
fn viewer_for(args: &ViewArgs, field: &LightField) -> Result<Viewer> {
    let mut views = field.views.clone();
    if views.is_empty() {
        bail!(
            "{}: the field has no views to start from",
            args.field.display()
        );
    }
    let index = view_index(&views, args.view.as_deref(), &args.field)?;
    for v in &mut views {
        if let Some(w) = args.width {
            v.width = w;
        }
        if let Some(h) = args.height {
            v.height = h;
        }
    }
    let mut config = ViewerConfig::for_field(field);
    config.frame_budget = args.budget_ms / 1e3;
    if let Some(s) = args.speed {
        config.move_speed = s;
    }
    let settings = RenderSettings {
        reconstruction: args.reconstruction,
        samples: args.spp,
        ..RenderSettings::default()
    };
    let mut viewer = Viewer::new(views, index, settings, config);
    viewer.exposure = args.exposure;
    Ok(viewer)
}

/// The window of `w x h` pixels, or an error saying which display failed.
fn open_window(args: &ViewArgs, w: usize, h: usize) -> Result<Window> {
    let mut window = Window::new(
        &format!("vlf view - {}", args.field.display()),
        w,
        h,
        WindowOptions::default(),
    )
    .map_err(|e| {
        let display = std::env::var("DISPLAY").unwrap_or_default();
        let wayland = std::env::var("WAYLAND_DISPLAY").unwrap_or_default();
        anyhow!(
            "cannot open a window (DISPLAY='{display}', WAYLAND_DISPLAY='{wayland}'): {e}; \
             is the display server running and reachable?"
        )
    })?;
    window.set_target_fps(60);
    Ok(window)
}

/// Hands the frames the render thread finished to the viewer and the
/// viewer's next request to the thread.
fn exchange_frames(worker: &RenderWorker, viewer: &mut Viewer) -> Result<()> {
    loop {
        match worker.try_recv() {
            Ok(Some(frame)) => viewer.frame_done(frame),
            Ok(None) => break,
            Err(()) => bail!("the render thread stopped"),
        }
    }
    if let Some(request) = viewer.next_request() {
        if !worker.submit(request) {
            bail!("the render thread stopped");
        }
    }
    Ok(())
}

/// Saves a screenshot as the next numbered PNG in `dir`, saying where (a
/// failure is reported and the viewer goes on).
fn save_screenshot(image: &vlf::image::Image, dir: &Path, shots: &mut u32) {
    match next_screenshot_path(dir, shots) {
        Ok(path) => match image.save(&path) {
            Ok(()) => println!("screenshot: {}", path.display()),
            Err(e) => eprintln!("screenshot failed: {e}"),
        },
        Err(e) => eprintln!("screenshot failed: {}", super::error_text(&e)),
    }
}

/// The next unused `vlf-screenshot-NNNN.png` in `dir`.
fn next_screenshot_path(dir: &Path, counter: &mut u32) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    loop {
        *counter += 1;
        let path = dir.join(format!("vlf-screenshot-{:04}.png", counter));
        if !path.exists() {
            return Ok(path);
        }
        if *counter > 1_000_000 {
            bail!("{}: too many screenshots", dir.display());
        }
    }
}

fn print_summary(viewer: &Viewer, wall: Duration) {
    let s = &viewer.stats;
    println!(
        "frames: {} in {:.1} s; last {:.1} ms, recent average {:.1} ms ({:.1} frames/s)",
        s.frames,
        wall.as_secs_f64(),
        s.last_seconds * 1e3,
        s.average_seconds * 1e3,
        s.fps()
    );
    for (i, (&n, &secs)) in s
        .frames_by_scale
        .iter()
        .zip(&s.seconds_by_scale)
        .enumerate()
    {
        if n > 0 {
            let scale = 1u32 << i;
            println!(
                "  at 1/{scale} resolution ({}x{}): {n} frames, mean {:.1} ms",
                viewer.width().div_ceil(scale),
                viewer.height().div_ceil(scale),
                secs / n as f64 * 1e3
            );
        }
    }
}
