//! The walkthrough viewer driven without a window, camera paths, and the
//! `vlf walk` / `vlf view` commands.

use glam::{Vec2, Vec3};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use vlf::build::{build_field, BuildHooks};
use vlf::field::FieldParams;
use vlf::fieldfile::LightField;
use vlf::propagate::PropagationParams;
use vlf::render::{Reconstruction, RenderSettings};
use vlf::scene::View;
use vlf::viewer::path::{CameraPath, PathError};
use vlf::viewer::{
    render_request, Action, Control, Frame, Input, RenderWorker, Viewer, ViewerConfig,
};

const SIZE: u32 = 48;

fn field() -> &'static LightField {
    static FIELD: OnceLock<LightField> = OnceLock::new();
    FIELD.get_or_init(|| {
        build_field(
            &vlf::mitsuba::demo_scene(),
            "demo",
            FieldParams { n: 40, m: 4 },
            &PropagationParams::default(),
            &mut BuildHooks {
                phase: &mut |_, _| {},
                tick: &|_| {},
                cycle: &mut |_| {},
            },
        )
    })
}

fn demo_view() -> View {
    View::look_at(
        "demo",
        Vec3::new(0.0, 0.0, 3.4),
        Vec3::new(0.0, 0.0, -0.2),
        Vec3::Y,
        40.0,
        SIZE,
        SIZE,
    )
}

fn config() -> ViewerConfig {
    ViewerConfig {
        move_speed: 2.0,
        fast_factor: 4.0,
        look_sensitivity: 0.005,
        turn_speed: 1.0,
        frame_budget: 0.05,
        max_scale: 4,
        settle_time: 0.2,
        aperture_step: 0.01,
    }
}

fn viewer() -> Viewer {
    Viewer::new(vec![demo_view()], 0, RenderSettings::default(), config())
}

fn hold(c: Control, dt: f32) -> Input {
    Input {
        dt,
        held: vec![c],
        ..Input::default()
    }
}

fn press(c: Control) -> Input {
    Input {
        dt: 0.01,
        pressed: vec![c],
        ..Input::default()
    }
}

fn idle(dt: f32) -> Input {
    Input {
        dt,
        ..Input::default()
    }
}

fn close(a: Vec3, b: Vec3, eps: f32) -> bool {
    (a - b).length() <= eps
}

/// Renders whatever the viewer asks for, synchronously, and hands it back.
fn pump(v: &mut Viewer) -> Option<Frame> {
    let req = v.next_request()?;
    let frame = render_request(field(), &req);
    v.frame_done(frame.clone());
    Some(frame)
}

#[test]
fn starts_at_the_view() {
    let v = viewer();
    let view = v.camera.view(1);
    assert_eq!(view, demo_view());
}

#[test]
fn forward_key_moves_speed_dt_n() {
    let mut v = viewer();
    let start = v.camera.eye;
    let forward = v.camera.forward();
    let (n, dt) = (10, 0.05);
    for _ in 0..n {
        v.update(&hold(Control::Forward, dt));
    }
    let expected = start + forward * (2.0 * dt * n as f32);
    assert!(
        close(v.camera.eye, expected, 1e-5),
        "{} vs {expected}",
        v.camera.eye
    );
    assert!(close(v.camera.eye, Vec3::new(0.0, 0.0, 2.4), 1e-5));
    for _ in 0..n {
        v.update(&hold(Control::Back, dt));
    }
    assert!(close(v.camera.eye, start, 1e-5));
    assert_eq!(v.camera.forward(), forward, "moving does not turn");
}

#[test]
fn strafe_rise_and_fast() {
    let mut v = viewer();
    v.update(&hold(Control::Right, 0.1));
    assert!(
        close(v.camera.eye, Vec3::new(0.2, 0.0, 3.4), 1e-5),
        "{}",
        v.camera.eye
    );
    v.update(&hold(Control::Left, 0.1));
    v.update(&hold(Control::Up, 0.1));
    assert!(
        close(v.camera.eye, Vec3::new(0.0, 0.2, 3.4), 1e-5),
        "{}",
        v.camera.eye
    );
    v.update(&hold(Control::Down, 0.1));
    v.update(&Input {
        dt: 0.1,
        held: vec![Control::Forward, Control::Fast],
        ..Input::default()
    });
    assert!(
        close(v.camera.eye, Vec3::new(0.0, 0.0, 3.4 - 0.8), 1e-5),
        "{}",
        v.camera.eye
    );
    // Opposite keys cancel; a huge dt is clamped to 0.25 s.
    v.update(&Input {
        dt: 1e9,
        held: vec![Control::Forward, Control::Back],
        ..Input::default()
    });
    assert!(close(v.camera.eye, Vec3::new(0.0, 0.0, 2.6), 1e-5));
    v.update(&hold(Control::Forward, f32::NAN));
    assert!(v.camera.eye.is_finite());
}

#[test]
fn mouse_look_turns_by_the_expected_angle() {
    let mut v = viewer();
    let f0 = v.camera.forward();
    let right0 = v.camera.right();
    v.update(&Input {
        dt: 0.01,
        look: Vec2::new(100.0, 0.0),
        ..Input::default()
    });
    let f1 = v.camera.forward();
    let angle = f0.dot(f1).clamp(-1.0, 1.0).acos();
    assert!((angle - 0.5).abs() < 1e-4, "turned {angle}");
    assert!(f1.dot(right0) > 0.0, "dragging right turns right");
    assert!(f1.y.abs() < 1e-6, "a horizontal drag keeps the horizon");
    // Dragging up (negative y) looks up.
    v.update(&Input {
        dt: 0.01,
        look: Vec2::new(0.0, -100.0),
        ..Input::default()
    });
    let f2 = v.camera.forward();
    assert!((f2.y - 0.5f32.sin()).abs() < 1e-4, "pitch {}", f2.y.asin());
    // The view stays orthonormal.
    let view = v.camera.view(1);
    assert!((view.forward.length() - 1.0).abs() < 1e-5);
    assert!((view.up.length() - 1.0).abs() < 1e-5);
    assert!(view.forward.dot(view.up).abs() < 1e-5);
    // Pitch stops short of straight up.
    v.update(&Input {
        dt: 0.01,
        look: Vec2::new(0.0, -1e6),
        ..Input::default()
    });
    assert!(v.camera.forward().y < 0.9999 && v.camera.forward().y > 0.999);
    // Turn keys turn at turn_speed.
    let mut v = viewer();
    v.update(&hold(Control::TurnLeft, 0.25));
    let angle = f0.dot(v.camera.forward()).acos();
    assert!((angle - 0.25).abs() < 1e-4);
    assert!(v.camera.forward().dot(right0) < 0.0);
    // Non-finite mouse input is ignored.
    v.update(&Input {
        dt: 0.01,
        look: Vec2::new(f32::NAN, f32::INFINITY),
        ..Input::default()
    });
    assert!(v.camera.forward().is_finite());
}

#[test]
fn setting_keys_change_settings() {
    let mut v = viewer();
    v.update(&press(Control::ZoomIn));
    assert!((v.camera.lens.fov_deg - 40.0 / 1.1).abs() < 1e-4);
    v.update(&press(Control::ZoomOut));
    assert!((v.camera.lens.fov_deg - 40.0).abs() < 1e-4);
    for _ in 0..100 {
        v.update(&press(Control::ZoomOut));
    }
    assert!(v.camera.lens.fov_deg <= 170.0);

    assert_eq!(v.camera.lens.aperture_radius, 0.0);
    v.update(&press(Control::ApertureUp));
    assert!((v.camera.lens.aperture_radius - 0.01).abs() < 1e-7);
    v.update(&press(Control::ApertureUp));
    assert!((v.camera.lens.aperture_radius - 0.015).abs() < 1e-7);
    v.update(&press(Control::ApertureDown));
    assert!((v.camera.lens.aperture_radius - 0.01).abs() < 1e-7);
    v.update(&press(Control::ApertureDown));
    assert_eq!(v.camera.lens.aperture_radius, 0.0, "back to a pinhole");

    let d = v.camera.lens.focus_distance;
    v.update(&press(Control::FocusNearer));
    assert!((v.camera.lens.focus_distance - d / 1.1).abs() < 1e-5);
    v.update(&press(Control::FocusFarther));
    v.update(&press(Control::FocusFarther));
    assert!((v.camera.lens.focus_distance - d * 1.1).abs() < 1e-4);

    v.update(&press(Control::ExposureUp));
    v.update(&press(Control::ExposureUp));
    v.update(&press(Control::ExposureDown));
    assert_eq!(v.exposure, 0.5);

    assert_eq!(v.settings.reconstruction, Reconstruction::Interpolated);
    v.update(&press(Control::CycleReconstruction));
    assert_eq!(v.settings.reconstruction, Reconstruction::Lens);
    v.update(&press(Control::CycleReconstruction));
    assert_eq!(v.settings.reconstruction, Reconstruction::Nearest);
    v.update(&press(Control::CycleReconstruction));
    assert_eq!(v.settings.reconstruction, Reconstruction::Interpolated);

    assert!(v.overlay);
    v.update(&press(Control::ToggleOverlay));
    assert!(!v.overlay);
    assert_eq!(v.update(&press(Control::Quit)), vec![Action::Quit]);

    let status = v.status_lines().join(" ");
    assert!(status.contains("fps") && status.contains("ms"), "{status}");
    assert!(
        status.contains("interpolated") && status.contains("ev +0.5"),
        "{status}"
    );
}

#[test]
fn moving_changes_the_image_and_returning_restores_it() {
    let mut v = viewer();
    let first = pump(&mut v).expect("a first frame");
    assert_eq!(first.request.scale, 1);
    assert_eq!((first.image.width, first.image.height), (SIZE, SIZE));
    assert!(
        first.image.pixels.iter().any(|p| p.length() > 0.0),
        "the demo is lit"
    );
    assert!(
        v.next_request().is_none(),
        "nothing to do when the picture is current"
    );

    for _ in 0..5 {
        v.update(&hold(Control::Forward, 0.05));
    }
    v.update(&idle(1.0));
    let moved = pump(&mut v).expect("a frame after moving");
    assert_eq!(moved.request.view.origin, v.camera.eye);
    assert_ne!(moved.image, first.image, "moving the eye changes the image");

    v.update(&press(Control::Reset));
    let back = pump(&mut v).expect("a frame after reset");
    assert_eq!(back.request.view, first.request.view);
    assert_eq!(
        back.image, first.image,
        "returning restores the image bit for bit"
    );

    // Turning and returning by mouse also restores it.
    v.update(&Input {
        dt: 0.01,
        look: Vec2::new(40.0, 0.0),
        ..Input::default()
    });
    v.update(&idle(1.0));
    let turned = pump(&mut v).expect("a frame after turning");
    assert_ne!(turned.image, first.image);

    // A settings key alone asks for a new frame.
    v.update(&press(Control::Reset));
    pump(&mut v);
    v.update(&press(Control::CycleReconstruction));
    let lens = pump(&mut v).expect("a frame after changing the reconstruction");
    assert_eq!(lens.request.settings.reconstruction, Reconstruction::Lens);
    // Exposure is applied when showing, without rendering again.
    v.update(&press(Control::ExposureUp));
    assert!(v.next_request().is_none());
    assert!(v.needs_redraw());
}

#[test]
fn input_keeps_flowing_while_a_frame_is_in_flight() {
    let mut v = viewer();
    let req = v.next_request().expect("first request");
    assert!(v.in_flight());
    for _ in 0..4 {
        v.update(&hold(Control::Forward, 0.05));
        assert!(v.next_request().is_none(), "one frame in flight at a time");
    }
    assert!(close(v.camera.eye, Vec3::new(0.0, 0.0, 3.0), 1e-5));
    v.frame_done(render_request(field(), &req));
    let next = v
        .next_request()
        .expect("the newest camera is rendered next");
    assert_eq!(next.view.origin, v.camera.eye);
}

#[test]
fn resolution_drops_while_moving_and_slow_and_returns_when_still() {
    let mut v = viewer();
    let slow_frame = |v: &mut Viewer, seconds: f64| -> u32 {
        let req = v.next_request().expect("a request");
        let scale = req.scale;
        let mut frame = render_request(field(), &req);
        frame.seconds = seconds;
        v.frame_done(frame);
        scale
    };
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(
        slow_frame(&mut v, 0.2),
        1,
        "the first moving frame is at full size"
    );
    v.update(&hold(Control::Forward, 0.02));
    let req = v.next_request().expect("request at half size");
    assert_eq!(req.scale, 2);
    assert_eq!((req.view.width, req.view.height), (SIZE / 2, SIZE / 2));
    let mut f = render_request(field(), &req);
    f.seconds = 0.2;
    v.frame_done(f);
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(slow_frame(&mut v, 0.2), 4);
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(
        slow_frame(&mut v, 0.2),
        4,
        "never below the largest reduction"
    );
    assert_eq!(v.scale(), 4);

    // The picture shown is upscaled to the window.
    let mut buffer = Vec::new();
    v.compose(&mut buffer);
    assert_eq!(buffer.len(), (SIZE * SIZE) as usize);
    assert!(
        v.status_lines()[0].contains("1/4"),
        "{:?}",
        v.status_lines()
    );

    // Still: the next frame is full size again.
    v.update(&idle(0.5));
    assert!(!v.is_moving());
    let req = v.next_request().expect("a full-size frame when still");
    assert_eq!(req.scale, 1);
    assert_eq!((req.view.width, req.view.height), (SIZE, SIZE));
    v.frame_done(render_request(field(), &req));
    assert!(v.next_request().is_none());

    // Moving again starts at the reduction found before; fast frames raise the resolution.
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(slow_frame(&mut v, 0.001), 4);
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(slow_frame(&mut v, 0.001), 2);
    v.update(&hold(Control::Forward, 0.02));
    assert_eq!(slow_frame(&mut v, 0.001), 1);
}

#[test]
fn screenshot_waits_for_the_full_size_frame() {
    let mut v = viewer();
    v.update(&hold(Control::Forward, 0.02));
    let req = v.next_request().expect("a request");
    let mut f = render_request(field(), &req);
    f.seconds = 1.0;
    v.frame_done(f);
    v.update(&hold(Control::Forward, 0.02));
    v.update(&press(Control::ExposureUp));
    v.update(&Input {
        dt: 0.01,
        held: vec![Control::Forward],
        pressed: vec![Control::Screenshot],
        ..Input::default()
    });
    assert!(v.take_screenshot().is_none(), "the frame shown is stale");
    let frame = pump(&mut v).expect("a frame for the screenshot");
    assert_eq!(
        frame.request.scale, 1,
        "screenshots are full size even while moving"
    );
    let shot = v.take_screenshot().expect("the screenshot");
    assert_eq!((shot.width, shot.height), (SIZE, SIZE));
    assert_eq!(shot, frame.image.exposed(0.5));
    assert!(
        v.take_screenshot().is_none(),
        "one screenshot per key press"
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("shot.png");
    shot.save(&path).expect("saving the screenshot");
    assert!(path.exists());
}

#[test]
fn compose_draws_the_frame_and_the_status_line() {
    let mut v = viewer();
    let mut buffer = Vec::new();
    v.compose(&mut buffer);
    assert_eq!(buffer.len(), (SIZE * SIZE) as usize);
    pump(&mut v);
    v.overlay = false;
    v.compose(&mut buffer);
    let plain = buffer.clone();
    assert!(plain.iter().any(|&p| p != 0), "the frame is visible");
    assert!(!v.needs_redraw());
    v.overlay = true;
    v.compose(&mut buffer);
    assert!(buffer.contains(&0x00ff_ff80), "text is drawn");
    assert_ne!(buffer, plain);
    // Brighter exposure, brighter picture.
    v.overlay = false;
    v.exposure = 2.0;
    v.compose(&mut buffer);
    let sum = |b: &[u32]| b.iter().map(|p| ((p >> 8) & 0xff) as u64).sum::<u64>();
    assert!(sum(&buffer) > sum(&plain));
}

#[test]
fn next_view_and_empty_views() {
    let mut other = demo_view();
    other.name = "side".into();
    other.origin = Vec3::new(2.0, 0.0, 0.0);
    other.forward = Vec3::NEG_X;
    let mut v = Viewer::new(
        vec![demo_view(), other.clone()],
        1,
        RenderSettings::default(),
        config(),
    );
    assert_eq!(v.camera.eye, other.origin);
    v.update(&press(Control::NextView));
    assert_eq!(v.camera.eye, demo_view().origin);
    v.update(&press(Control::NextView));
    assert_eq!(v.camera.view(1), other);
    // No views, or an index out of range, still gives a usable viewer.
    let v = Viewer::new(Vec::new(), 7, RenderSettings::default(), config());
    assert!(v.width() > 0 && v.height() > 0);
    let v = Viewer::new(vec![demo_view()], 7, RenderSettings::default(), config());
    assert_eq!(v.camera.view(1), demo_view());
}

#[test]
fn worker_renders_off_the_input_thread() {
    let field = Arc::new(field().clone());
    let worker = RenderWorker::spawn(field.clone()).expect("worker");
    let mut v = viewer();
    let req = v.next_request().expect("a request");
    let t = Instant::now();
    assert!(worker.submit(req.clone()));
    assert!(
        t.elapsed() < Duration::from_millis(20),
        "submitting does not wait for the render"
    );
    let frame = worker
        .recv_timeout(Duration::from_secs(30))
        .expect("a frame");
    assert_eq!(frame.request.id, req.id);
    assert_eq!(frame.image, render_request(&field, &req).image);
    assert!(frame.seconds > 0.0);
    v.frame_done(frame);
    assert!(!v.in_flight());
    assert!(matches!(worker.try_recv(), Ok(None)));
}

// ---- camera paths ----

const PATH: &str = r#"{
  "fps": 10,
  "keyframes": [
    { "time": 0, "eye": [0, 0, 3.4], "look_at": [0, 0, -0.2], "fov": 40 },
    { "time": 1, "eye": [0.5, 0.2, 1.5], "look_at": [0, 0, -0.5] },
    { "time": 2.5, "eye": [-0.4, 0, 0.5], "look_at": [0.5, -0.5, -0.7], "fov": 60, "aperture": 0.05 },
    { "time": 3, "eye": [0, 0, 2], "look_at": [0, 0, 0], "up": [0.1, 1, 0], "aperture": 0 }
  ]
}"#;

fn path() -> CameraPath {
    CameraPath::parse(PATH, "test.json", None).expect("valid path")
}

#[test]
fn path_passes_through_its_key_frames() {
    let p = path();
    assert_eq!(p.fps, Some(10.0));
    for k in &p.keys {
        let s = p.sample(k.time);
        assert!(close(s.eye, k.eye, 1e-6), "{} vs {}", s.eye, k.eye);
        assert!(close(s.look_at, k.look_at, 1e-6));
        assert!((s.fov - k.fov).abs() < 1e-5);
        assert!((s.aperture - k.aperture).abs() < 1e-6);
        assert!((s.focus_distance - k.focus_distance).abs() < 1e-5);
    }
    // Inherited and default values.
    assert_eq!(p.keys[1].fov, 40.0);
    assert_eq!(p.keys[1].aperture, 0.0);
    assert!((p.keys[1].focus_distance - (p.keys[1].look_at - p.keys[1].eye).length()).abs() < 1e-6);
    assert_eq!(p.keys[0].up, Vec3::Y);
    assert!((p.keys[3].up - Vec3::new(0.1, 1.0, 0.0).normalize()).length() < 1e-6);
    // Outside the time span, the ends hold.
    assert_eq!(p.sample(-5.0), p.sample(0.0));
    assert_eq!(p.sample(99.0), p.sample(3.0));
    assert_eq!(p.sample(f64::NAN), p.sample(0.0));
}

#[test]
fn path_is_smooth() {
    let p = path();
    let h = 1e-3;
    // Velocity is continuous across the interior key frames (C1).
    for k in &p.keys[1..p.keys.len() - 1] {
        let before = (p.sample(k.time).eye - p.sample(k.time - h).eye) / h as f32;
        let after = (p.sample(k.time + h).eye - p.sample(k.time).eye) / h as f32;
        let jump = (before - after).length();
        assert!(
            jump < 0.05 * before.length().max(1.0),
            "velocity jumps by {jump} at t = {}",
            k.time
        );
    }
    // No sample jumps far between frames.
    let times = p.frame_times(100.0);
    for w in times.windows(2) {
        let d = (p.sample(w[1]).eye - p.sample(w[0]).eye).length();
        assert!(d < 0.1, "jump of {d} at t = {}", w[0]);
    }
    // Every sample gives an orthonormal camera and a valid lens.
    for &t in &times {
        let s = p.sample(t);
        let dir = (s.look_at - s.eye).normalize();
        assert!((s.up.length() - 1.0).abs() < 1e-4 && s.up.dot(dir).abs() < 1e-4);
        assert!(
            s.aperture >= 0.0 && s.aperture <= 0.05 + 1e-6,
            "aperture {} overshoots",
            s.aperture
        );
        assert!(
            s.fov >= 40.0 - 1e-3 && s.fov <= 60.0 + 1e-3,
            "fov {} overshoots",
            s.fov
        );
        let v = s.view("f", 8, 8);
        assert_eq!((v.width, v.height), (8, 8));
        assert!(v.forward.is_finite() && v.up.is_finite());
    }
}

#[test]
fn evenly_spaced_collinear_keys_move_at_constant_speed() {
    let text = r#"{"keyframes": [
        {"time": 0, "eye": [0, 0, 0], "look_at": [0, 0, -1]},
        {"time": 1, "eye": [1, 0, 0], "look_at": [1, 0, -1]},
        {"time": 2, "eye": [2, 0, 0], "look_at": [2, 0, -1]},
        {"time": 3, "eye": [3, 0, 0], "look_at": [3, 0, -1]}]}"#;
    let p = CameraPath::parse(text, "line.json", None).expect("valid");
    for i in 0..=30 {
        let t = 0.5 + i as f64 * (2.0 / 30.0);
        let x = p.sample(t).eye.x;
        assert!((x - t as f32).abs() < 1e-5, "x({t}) = {x}");
    }
}

#[test]
fn frame_times_cover_the_path() {
    let p = path();
    let t = p.frame_times(10.0);
    assert_eq!(t.len(), 31);
    assert_eq!(t[0], 0.0);
    assert!((t[30] - 3.0).abs() < 1e-9);
    assert!(p.frame_times(0.0).is_empty());
    let one = CameraPath::parse(
        r#"{"keyframes": [{"time": 2, "eye": [0, 0, 3], "look_at": [0, 0, 0]}]}"#,
        "one.json",
        None,
    )
    .expect("a single key frame is a still");
    assert_eq!(one.frame_times(30.0), vec![2.0]);
    assert_eq!(one.sample(5.0).eye, Vec3::new(0.0, 0.0, 3.0));
}

#[test]
fn defaults_come_from_the_field_view() {
    let mut view = demo_view();
    view.fov_deg = 55.0;
    view.aperture_radius = 0.02;
    let p = CameraPath::parse(
        r#"{"keyframes": [{"time": 0, "eye": [0, 0, 3], "look_at": [0, 0, 0]}]}"#,
        "d.json",
        Some(&view),
    )
    .expect("valid");
    assert_eq!(p.keys[0].fov, 55.0);
    assert_eq!(p.keys[0].aperture, 0.02);
    assert_eq!(p.keys[0].focus_distance, 3.0);
}

#[test]
fn the_example_path_is_valid() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/walk.json");
    let p = CameraPath::load(&file, None).expect("examples/walk.json is valid");
    assert!(p.keys.len() >= 3);
    assert!(p.end() > p.start());
}

fn parse_err(text: &str) -> String {
    match CameraPath::parse(text, "bad.json", None) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn path_file_errors_name_the_file_the_key_frame_and_the_problem() {
    // Syntax: file, line and column.
    let e = parse_err("{\n  \"keyframes\": [\n    { \"time\": 0 \"eye\": [0, 0, 1] }\n  ]\n}");
    assert!(e.starts_with("bad.json:3:"), "{e}");
    // A missing field.
    let e = parse_err(r#"{"keyframes": [{"time": 0, "look_at": [0, 0, 0]}]}"#);
    assert!(
        e.starts_with("bad.json:1:") && e.contains("missing field `eye`"),
        "{e}"
    );
    // A misspelt field.
    let e = parse_err("{\"keyframes\": [\n{\"time\": 0, \"eye\": [0,0,1], \"lookat\": [0,0,0]}]}");
    assert!(e.starts_with("bad.json:2:") && e.contains("lookat"), "{e}");
    // A wrong type.
    let e = parse_err(r#"{"keyframes": [{"time": "zero", "eye": [0,0,1], "look_at": [0,0,0]}]}"#);
    assert!(
        e.contains("bad.json:1:") && e.contains("invalid type"),
        "{e}"
    );
    let e = parse_err(r#"{"keyframes": [{"time": 0, "eye": [0,0], "look_at": [0,0,0]}]}"#);
    assert!(e.contains("bad.json:1:"), "{e}");

    let key = |json: &str| {
        format!(
            r#"{{"keyframes": [{{"time": 0, "eye": [0, 0, 3], "look_at": [0, 0, 0]}}, {json}]}}"#
        )
    };
    let cases = [
        (
            key(r#"{"time": 0, "eye": [0,0,2], "look_at": [0,0,0]}"#),
            "later than the previous",
        ),
        (
            key(r#"{"time": 1, "eye": [0,0,2], "look_at": [0,0,2]}"#),
            "look_at must differ from eye",
        ),
        (
            key(r#"{"time": 1, "eye": [0,0,2], "look_at": [0,0,0], "fov": 200}"#),
            "fov 200",
        ),
        (
            key(r#"{"time": 1, "eye": [0,0,2], "look_at": [0,0,0], "aperture": -1}"#),
            "aperture -1",
        ),
        (
            key(r#"{"time": 1, "eye": [0,0,2], "look_at": [0,0,0], "focus_distance": 0}"#),
            "focus_distance 0",
        ),
        (
            key(r#"{"time": 1, "eye": [0,2,0], "look_at": [0,0,0]}"#),
            "parallel",
        ),
        (
            key(r#"{"time": 1, "eye": [0,0,2], "look_at": [0,0,0], "up": [0,0,0]}"#),
            "up must be",
        ),
        (
            key(r#"{"time": 1e400, "eye": [0,0,2], "look_at": [0,0,0]}"#),
            "bad.json:1:",
        ),
    ];
    for (text, wanted) in &cases {
        let e = parse_err(text);
        assert!(e.contains(wanted), "{e} should say {wanted}");
        if !wanted.starts_with("bad.json:1") {
            assert!(e.starts_with("bad.json: key frame 1 (time "), "{e}");
        }
    }
    let e = parse_err(r#"{"keyframes": []}"#);
    assert!(
        e.starts_with("bad.json:") && e.contains("at least one key frame"),
        "{e}"
    );
    let e =
        parse_err(r#"{"fps": 0, "keyframes": [{"time": 0, "eye": [0,0,1], "look_at": [0,0,0]}]}"#);
    assert!(e.contains("fps 0"), "{e}");
    let e = parse_err(
        r#"{"width": 0, "keyframes": [{"time": 0, "eye": [0,0,1], "look_at": [0,0,0]}]}"#,
    );
    assert!(e.contains("width 0"), "{e}");
    match CameraPath::load(std::path::Path::new("/nonexistent/walk.json"), None) {
        Err(e @ PathError::Io { .. }) => assert!(e.to_string().contains("/nonexistent/walk.json")),
        other => panic!("{other:?}"),
    }
}

// ---- the commands ----

fn saved_field(dir: &std::path::Path) -> std::path::PathBuf {
    let mut f = field().clone();
    for v in &mut f.views {
        v.width = 32;
        v.height = 32;
    }
    let file = dir.join("tiny.vlf");
    f.save(&file).expect("saving the field");
    file
}

#[test]
fn walk_writes_numbered_frames() {
    let dir = tempfile::tempdir().expect("temp dir");
    let field_file = saved_field(dir.path());
    let path_file = dir.path().join("p.json");
    std::fs::write(
        &path_file,
        r#"{"keyframes": [
            {"time": 0, "eye": [0, 0, 3.4], "look_at": [0, 0, -0.2]},
            {"time": 0.2, "eye": [0.2, 0, 2.5], "look_at": [0, 0, -0.2]}]}"#,
    )
    .expect("writing the path");
    let out = dir.path().join("frames");
    let result = std::process::Command::new(env!("CARGO_BIN_EXE_vlf"))
        .arg("walk")
        .arg(&field_file)
        .arg("--path")
        .arg(&path_file)
        .arg("-o")
        .arg(&out)
        .args(["--fps", "10", "--width", "24", "--height", "16"])
        .output()
        .expect("running vlf walk");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&result.stderr)
    );
    for i in 0..3 {
        let f = out.join(format!("frame_{i:04}.png"));
        let img = vlf::image::Image::load(&f).expect("a frame");
        assert_eq!((img.width, img.height), (24, 16));
    }
    assert!(!out.join("frame_0003.png").exists());
    assert!(
        stdout.contains(" ms") && stdout.contains("rendered 3 frames"),
        "{stdout}"
    );
    let first = vlf::image::Image::load(&out.join("frame_0000.png")).expect("frame 0");
    let last = vlf::image::Image::load(&out.join("frame_0002.png")).expect("frame 2");
    assert_ne!(first, last, "the camera moved");

    // A broken path file: the error names it, and nothing panics.
    std::fs::write(
        &path_file,
        "{\"keyframes\": [\n {\"time\": 0, \"eye\": [0, 0, 3]}]}",
    )
    .expect("writing");
    let result = std::process::Command::new(env!("CARGO_BIN_EXE_vlf"))
        .arg("walk")
        .arg(&field_file)
        .arg("--path")
        .arg(&path_file)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("running vlf walk");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("p.json:2:") && stderr.contains("missing field `look_at`"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn view_without_a_display_says_so() {
    let result = std::process::Command::new(env!("CARGO_BIN_EXE_vlf"))
        .args(["view", "/nonexistent.vlf"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("running vlf view");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no display") && stderr.contains("DISPLAY"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
