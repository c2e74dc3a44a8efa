//! Key-framed camera paths: the JSON format of `vlf walk --path`, its
//! validation and its smooth interpolation.
//!
//! Positions (eye and point looked at) follow a Catmull-Rom spline through
//! the key frames, timed by the key frames' times (a cubic Hermite curve with
//! tangents from the neighbouring key frames); field of view, aperture and
//! focus distance follow monotone cubic curves that never overshoot (an
//! aperture never goes negative); the up vector is interpolated the same way
//! and made orthogonal to the viewing direction.

use crate::scene::{FovAxis, View};
use glam::Vec3;
use serde::Deserialize;
use std::path::Path;
use thiserror::Error;

/// A path file that cannot be used.
#[derive(Debug, Error)]
pub enum PathError {
    /// The file cannot be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the path format.
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What serde_json said.
        message: String,
    },
    /// The path as a whole is wrong.
    #[error("{file}: {message}")]
    Path {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// One key frame is wrong.
    #[error("{file}: key frame {index} (time {time}): {message}")]
    KeyFrame {
        /// The file.
        file: String,
        /// Index of the key frame in `keyframes`, from 0.
        index: usize,
        /// Its time.
        time: f64,
        /// What is wrong.
        message: String,
    },
}

/// A path file as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathFile {
    /// Frames per second (the command line's `--fps` wins).
    #[serde(default)]
    pub fps: Option<f64>,
    /// Image width (the command line's `--width` wins).
    #[serde(default)]
    pub width: Option<u32>,
    /// Image height (the command line's `--height` wins).
    #[serde(default)]
    pub height: Option<u32>,
    /// The key frames, in increasing time.
    pub keyframes: Vec<KeyFrameSpec>,
}

/// A key frame as written; missing optional values are inherited.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyFrameSpec {
    /// Seconds from the start.
    pub time: f64,
    /// Eye position.
    pub eye: [f32; 3],
    /// Point looked at.
    pub look_at: [f32; 3],
    /// Up vector (default: the previous key frame's, first: the field view's).
    #[serde(default)]
    pub up: Option<[f32; 3]>,
    /// Horizontal field of view in degrees (default: inherited).
    #[serde(default)]
    pub fov: Option<f32>,
    /// Thin-lens aperture radius, 0 = pinhole (default: inherited).
    #[serde(default)]
    pub aperture: Option<f32>,
    /// Focus distance (default: the distance from the eye to `look_at`).
    #[serde(default)]
    pub focus_distance: Option<f32>,
}

/// A validated key frame with every value filled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyFrame {
    /// Seconds from the start.
    pub time: f64,
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub look_at: Vec3,
    /// Up vector (unit).
    pub up: Vec3,
    /// Horizontal field of view in degrees.
    pub fov: f32,
    /// Aperture radius.
    pub aperture: f32,
    /// Focus distance.
    pub focus_distance: f32,
}

/// A validated camera path.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPath {
    /// Frames per second given in the file, if any.
    pub fps: Option<f64>,
    /// Image width given in the file, if any.
    pub width: Option<u32>,
    /// Image height given in the file, if any.
    pub height: Option<u32>,
    /// Key frames in strictly increasing time.
    pub keys: Vec<KeyFrame>,
}

/// The camera at one instant of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSample {
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub look_at: Vec3,
    /// Up vector (unit, orthogonal to the viewing direction).
    pub up: Vec3,
    /// Horizontal field of view in degrees.
    pub fov: f32,
    /// Aperture radius.
    pub aperture: f32,
    /// Focus distance.
    pub focus_distance: f32,
}

impl CameraSample {
    /// The view of this sample, with the name and film size given.
    pub fn view(&self, name: &str, width: u32, height: u32) -> View {
        let mut v = View::look_at(
            name,
            self.eye,
            self.look_at,
            self.up,
            self.fov,
            width,
            height,
        );
        v.fov_axis = FovAxis::X;
        v.aperture_radius = self.aperture;
        v.focus_distance = self.focus_distance;
        v
    }
}

fn vec3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

impl CameraPath {
    /// Reads and validates a path file. `defaults` gives the up vector, field
    /// of view and aperture of the first key frame where the file has none.
    pub fn load(file: &Path, defaults: Option<&View>) -> Result<CameraPath, PathError> {
        let name = file.display().to_string();
        let text = std::fs::read_to_string(file).map_err(|source| PathError::Io {
            file: name.clone(),
            source,
        })?;
        Self::parse(&text, &name, defaults)
    }

    /// Parses and validates the text of a path file named `file` (for messages).
    pub fn parse(text: &str, file: &str, defaults: Option<&View>) -> Result<CameraPath, PathError> {
        let spec: PathFile = serde_json::from_str(text).map_err(|e| PathError::Syntax {
            file: file.to_string(),
            line: e.line(),
            column: e.column(),
            message: e
                .to_string()
                .split(" at line ")
                .next()
                .unwrap_or_default()
                .to_string(),
        })?;
        Self::from_spec(&spec, file, defaults)
    }

    /// Validates a parsed path file.
    pub fn from_spec(
        spec: &PathFile,
        file: &str,
        defaults: Option<&View>,
    ) -> Result<CameraPath, PathError> {
        check_path_values(spec, file)?;
        let mut inherited = Inherited::from_view(defaults);
        let mut keys: Vec<KeyFrame> = Vec::with_capacity(spec.keyframes.len());
        for (index, k) in spec.keyframes.iter().enumerate() {
            let key = key_frame(k, keys.last(), &mut inherited).map_err(|message| {
                PathError::KeyFrame {
                    file: file.to_string(),
                    index,
                    time: k.time,
                    message,
                }
            })?;
            keys.push(key);
        }
        Ok(CameraPath {
            fps: spec.fps,
            width: spec.width,
            height: spec.height,
            keys,
        })
    }

    /// Time of the first key frame.
    pub fn start(&self) -> f64 {
        self.keys.first().map_or(0.0, |k| k.time)
    }

    /// Time of the last key frame.
    pub fn end(&self) -> f64 {
        self.keys.last().map_or(0.0, |k| k.time)
    }

    /// Frame times at `fps` frames per second, from the first key frame to the last.
    pub fn frame_times(&self, fps: f64) -> Vec<f64> {
        if !(fps.is_finite() && fps > 0.0) {
            return Vec::new();
        }
        let count = ((self.end() - self.start()) * fps + 1e-6).floor() as usize + 1;
        (0..count).map(|i| self.start() + i as f64 / fps).collect()
    }

    /// The camera at time `t` (clamped to the path's time span).
    pub fn sample(&self, t: f64) -> CameraSample {
        let keys = &self.keys;
        let last = keys.len().saturating_sub(1);
        let Some(first) = keys.first() else {
            return CameraSample {
                eye: Vec3::new(0.0, 0.0, 3.0),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                fov: 40.0,
                aperture: 0.0,
                focus_distance: 3.0,
            };
        };
        let t = if t.is_finite() {
            t.clamp(self.start(), self.end())
        } else {
            self.start()
        };
        // The segment [i, i + 1] holding t.
        let i = keys
            .partition_point(|k| k.time <= t)
            .saturating_sub(1)
            .min(last.saturating_sub(1));
        if last == 0 {
            return sample_of(first, first.eye, first.look_at, first.up);
        }
        let (k0, k1) = (&keys[i], &keys[i + 1]);
        let h = (k1.time - k0.time) as f32;
        let s = (((t - k0.time) / (k1.time - k0.time)) as f32).clamp(0.0, 1.0);
        let times: Vec<f32> = keys.iter().map(|k| (k.time - first.time) as f32).collect();
        let vec_at = |get: &dyn Fn(&KeyFrame) -> Vec3| {
            let p: Vec<Vec3> = keys.iter().map(get).collect();
            let m0 = catmull_rom_tangent(&times, &p, i);
            let m1 = catmull_rom_tangent(&times, &p, i + 1);
            hermite(p[i], p[i + 1], m0 * h, m1 * h, s)
        };
        let scalar_at = |get: &dyn Fn(&KeyFrame) -> f32| {
            let v: Vec<f32> = keys.iter().map(get).collect();
            let m0 = monotone_tangent(&times, &v, i);
            let m1 = monotone_tangent(&times, &v, i + 1);
            hermite_scalar(v[i], v[i + 1], m0 * h, m1 * h, s)
        };
        let eye = vec_at(&|k| k.eye);
        let mut look_at = vec_at(&|k| k.look_at);
        if (look_at - eye).length() < 1e-6 {
            look_at = eye + (k1.look_at - k1.eye).normalize_or(Vec3::NEG_Z);
        }
        let dir = (look_at - eye).normalize_or(Vec3::NEG_Z);
        let mut up = vec_at(&|k| k.up);
        up -= dir * up.dot(dir);
        if up.length() < 1e-4 {
            up = if s < 0.5 { k0.up } else { k1.up };
            up -= dir * up.dot(dir);
        }
        let up = up.normalize_or(dir.any_orthonormal_vector());
        let fov = scalar_at(&|k| k.fov).clamp(1e-3, 179.0);
        let aperture = scalar_at(&|k| k.aperture).max(0.0);
        let focus_distance = scalar_at(&|k| k.focus_distance).max(1e-4);
        CameraSample {
            eye,
            look_at,
            up,
            fov,
            aperture,
            focus_distance,
        }
    }
}

/// Checks the values of a path file that belong to no key frame: frames per
/// second, film size, and that there is a key frame at all.
fn check_path_values(spec: &PathFile, file: &str) -> Result<(), PathError> {
    let path_err = |message: String| PathError::Path {
        file: file.to_string(),
        message,
    };
    if let Some(fps) = spec.fps {
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(path_err(format!("fps {fps} must lie in (0, 1000]")));
        }
    }
    for (what, v) in [("width", spec.width), ("height", spec.height)] {
        if let Some(v) = v {
            if v == 0 || v > 16384 {
                return Err(path_err(format!("{what} {v} must lie in 1..=16384")));
            }
        }
    }
    if spec.keyframes.is_empty() {
        return Err(path_err(
            "\"keyframes\" is empty: a path needs at least one key frame".into(),
        ));
    }
    Ok(())
}

/// The values a key frame inherits from the one before it (the first, from
/// the field's view).
struct Inherited {
    /// Up vector (unit).
    up: Vec3,
    /// Horizontal field of view in degrees.
    fov: f32,
    /// Aperture radius.
    aperture: f32,
}

impl Inherited {
    /// What the first key frame inherits: `defaults`' up vector, field of view
    /// and aperture, else +y, 40 degrees and a pinhole.
    fn from_view(defaults: Option<&View>) -> Inherited {
        Inherited {
            up: defaults.map_or(Vec3::Y, |v| v.up),
            fov: defaults.map_or(40.0, |v| v.fov_deg),
            aperture: defaults.map_or(0.0, |v| v.aperture_radius),
        }
    }
}

/// Validates key frame `k` after `prev` and fills in what it leaves out from
/// `inherited`, which then holds its values; the error says what is wrong.
fn key_frame(
    k: &KeyFrameSpec,
    prev: Option<&KeyFrame>,
    inherited: &mut Inherited,
) -> Result<KeyFrame, String> {
    check_key_time(k.time, prev)?;
    let (eye, look_at) = eye_and_look_at(k)?;
    let dir = look_at - eye;
    inherited.up = key_up(k.up, inherited.up, dir)?;
    if let Some(f) = k.fov {
        if !(f > 0.0 && f < 180.0) {
            return Err(format!("fov {f} must lie in (0, 180) degrees"));
        }
        inherited.fov = f;
    }
    if let Some(a) = k.aperture {
        if !(a.is_finite() && a >= 0.0) {
            return Err(format!("aperture {a} must be >= 0"));
        }
        inherited.aperture = a;
    }
    let focus_distance = match k.focus_distance {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => return Err(format!("focus_distance {d} must be > 0")),
        None => dir.length(),
    };
    Ok(KeyFrame {
        time: k.time,
        eye,
        look_at,
        up: inherited.up,
        fov: inherited.fov,
        aperture: inherited.aperture,
        focus_distance,
    })
}

/// Checks that a key frame's `time` is finite, not negative, and later than
/// the previous key frame's.
fn check_key_time(time: f64, prev: Option<&KeyFrame>) -> Result<(), String> {
    if !time.is_finite() || time < 0.0 {
        return Err("time must be a finite number >= 0".into());
    }
    if let Some(prev) = prev {
        if time <= prev.time {
            return Err(format!(
                "time must be later than the previous key frame's ({})",
                prev.time
            ));
        }
    }
    Ok(())
}

/// A key frame's eye and point looked at, checked to be finite and apart.
fn eye_and_look_at(k: &KeyFrameSpec) -> Result<(Vec3, Vec3), String> {
    let eye = vec3(k.eye);
    let look_at = vec3(k.look_at);
    if !eye.is_finite() {
        return Err("eye is not finite".into());
    }
    if !look_at.is_finite() {
        return Err("look_at is not finite".into());
    }
    if (look_at - eye).length() < 1e-6 {
        return Err("look_at must differ from eye".into());
    }
    Ok((eye, look_at))
}

/// A key frame's unit up vector: its own (`given`), else the one before it
/// (`inherited`); checked not to be parallel to the viewing direction `dir`.
fn key_up(given: Option<[f32; 3]>, inherited: Vec3, dir: Vec3) -> Result<Vec3, String> {
    let mut up = inherited;
    if let Some(u) = given {
        let u = vec3(u);
        if !u.is_finite() || u.length() < 1e-6 {
            return Err("up must be a finite non-zero vector".into());
        }
        up = u.normalize();
    }
    if dir.normalize().cross(up).length() < 1e-3 {
        return Err("up is parallel to the viewing direction (look_at - eye)".into());
    }
    Ok(up)
}

fn sample_of(k: &KeyFrame, eye: Vec3, look_at: Vec3, up: Vec3) -> CameraSample {
    let dir = (look_at - eye).normalize_or(Vec3::NEG_Z);
    let up = (up - dir * up.dot(dir)).normalize_or(dir.any_orthonormal_vector());
    CameraSample {
        eye,
        look_at,
        up,
        fov: k.fov,
        aperture: k.aperture,
        focus_distance: k.focus_distance,
    }
}

/// Catmull-Rom tangent (per unit time) at key `i` over non-uniform times;
/// one-sided at the ends.
fn catmull_rom_tangent(t: &[f32], p: &[Vec3], i: usize) -> Vec3 {
    let n = p.len();
    if n < 2 {
        return Vec3::ZERO;
    }
    let (a, b) = if i == 0 {
        (0, 1)
    } else if i == n - 1 {
        (n - 2, n - 1)
    } else {
        (i - 1, i + 1)
    };
    (p[b] - p[a]) / (t[b] - t[a])
}

/// A tangent that keeps the cubic within the key values (Fritsch-Carlson).
fn monotone_tangent(t: &[f32], v: &[f32], i: usize) -> f32 {
    let n = v.len();
    if n < 2 {
        return 0.0;
    }
    let secant = |j: usize| (v[j + 1] - v[j]) / (t[j + 1] - t[j]);
    if i == 0 || i == n - 1 {
        // Ends: flat, so a path starts and ends gently.
        return 0.0;
    }
    let (d0, d1) = (secant(i - 1), secant(i));
    if d0 == 0.0 || d1 == 0.0 || (d0 > 0.0) != (d1 > 0.0) {
        return 0.0;
    }
    let m = (v[i + 1] - v[i - 1]) / (t[i + 1] - t[i - 1]);
    let limit = 3.0 * d0.abs().min(d1.abs());
    m.clamp(-limit, limit)
}

fn hermite(p0: Vec3, p1: Vec3, m0: Vec3, m1: Vec3, s: f32) -> Vec3 {
    let (s2, s3) = (s * s, s * s * s);
    p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m0 * (s3 - 2.0 * s2 + s)
        + p1 * (-2.0 * s3 + 3.0 * s2)
        + m1 * (s3 - s2)
}

fn hermite_scalar(p0: f32, p1: f32, m0: f32, m1: f32, s: f32) -> f32 {
    let (s2, s3) = (s * s, s * s * s);
    p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m0 * (s3 - 2.0 * s2 + s)
        + p1 * (-2.0 * s3 + 3.0 * s2)
        + m1 * (s3 - s2)
}
