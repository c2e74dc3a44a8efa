//! Spectra in Mitsuba scenes turned into linear sRGB the way Mitsuba 3's RGB
//! variants (`scalar_rgb`) turn them, so that a vlf image and a Mitsuba
//! image of the same file agree in colour.
//!
//! Mitsuba's rule (`Properties::get_texture_impl` and
//! `spectrum_list_to_srgb` in its `src/core`), reimplemented here:
//!
//! - a sampled spectrum `S` (wavelength:value pairs, linearly interpolated,
//!   zero outside its first and last wavelength) is integrated against the
//!   CIE 1931 observer over 360-830 nm with 1000 evenly spaced points,
//!   `XYZ = sum cmf(w) S(w) [D65(w)] * 470 / 1000 / 106.75...`, then taken
//!   to linear sRGB (Rec. 709 primaries, D65 white). A reflectance is
//!   weighted by the D65 illuminant (normalised to luminance 1, so a flat
//!   reflectance of 1 is white 1) and clamped to [0, 1]; an emission is not
//!   weighted and only clamped at 0; an unbounded parameter (a conductor's
//!   `eta`, `k`) is weighted and clamped at 0.
//! - a uniform spectrum `v` is `v` grey, except as an emission, where it is
//!   `v * xyz_to_srgb(1, 1, 1)`, the slightly purple colour of an equal-energy
//!   light in sRGB.
//! - a black body (and the `regular`, `irregular` plugins), which Mitsuba's
//!   RGB variants refuse when rendering ("not implemented for non-spectral
//!   modes"), is integrated like a sampled spectrum: what Mitsuba's spectral
//!   variants render for it. Planck's law with Mitsuba's constants, in
//!   W m^-2 sr^-1 nm^-1.

use super::cie::{CIE_MAX, CIE_MIN, CIE_TABLE};
use glam::Vec3;

/// Integration points over [`CIE_MIN`, `CIE_MAX`] (Mitsuba's `steps`).
const STEPS: usize = 1000;
/// Scales the CIE curves so that a unit spectrum has luminance 1 (Mitsuba's
/// `MI_CIE_Y_NORMALIZATION`: the integral of `y_bar`, 106.75...).
const CIE_Y_NORMALIZATION: f64 = 1.0 / 106.750_259_399_414_06;
/// Scales the D65 table to luminance 1 (Mitsuba's `MI_CIE_D65_NORMALIZATION`).
const D65_NORMALIZATION: f64 = 1.0 / 98.997_417_518_762_55;

/// Speed of light (m/s), Planck's and Boltzmann's constants (CODATA 2014, as Mitsuba's blackbody).
const LIGHT_SPEED: f64 = 2.997_924_58e8;
const PLANCK: f64 = 6.626_070_04e-34;
const BOLTZMANN: f64 = 1.380_648_52e-23;

/// A spectrum as a scene gives it.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Spectrum {
    /// The same value at every wavelength.
    Uniform(f64),
    /// Values at increasing wavelengths (nm), interpolated linearly.
    Sampled {
        /// At least two, strictly increasing, positive and finite.
        wavelengths: Vec<f64>,
        /// One per wavelength, finite and non-negative.
        values: Vec<f64>,
    },
    /// Planck's law at `temperature` kelvin, zero outside `[min, max]` nm.
    Blackbody {
        /// Kelvin, > 0.
        temperature: f64,
        /// Shortest wavelength (nm).
        min: f64,
        /// Longest wavelength (nm).
        max: f64,
    },
}

/// What a colour parameter is for; it decides how a spectrum becomes RGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// A reflectance (bounded): D65-weighted, clamped to [0, 1].
    Reflectance,
    /// An unbounded non-emitting parameter (`eta`, `k`): D65-weighted, clamped at 0.
    Unbounded,
    /// An emitter's radiance or irradiance: not weighted, clamped at 0.
    Emission,
}

/// The sRGB of a spectrum, and the colour before clamping when it was out of gamut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Converted {
    /// Linear sRGB.
    pub rgb: Vec3,
    /// The unclamped colour, when clamping changed it (Mitsuba warns then too).
    pub clamped_from: Option<Vec3>,
}

impl Spectrum {
    /// Parses a `<spectrum value="...">`: one number (uniform) or
    /// `wavelength:value` pairs separated by commas and/or whitespace.
    pub fn parse(text: &str) -> Result<Spectrum, String> {
        let tokens: Vec<&str> = text
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        match tokens.as_slice() {
            [] => Err("is empty (expected a number or wavelength:value pairs)".into()),
            [one] if !one.contains(':') => {
                let v = parse_number(one).ok_or_else(|| {
                    format!("'{one}' is neither a number nor wavelength:value pairs")
                })?;
                Ok(Spectrum::Uniform(v))
            }
            pairs => {
                let mut wavelengths = Vec::with_capacity(pairs.len());
                let mut values = Vec::with_capacity(pairs.len());
                for pair in pairs {
                    let parsed = pair
                        .split_once(':')
                        .and_then(|(w, v)| Some((parse_number(w)?, parse_number(v)?)));
                    let Some((w, v)) = parsed else {
                        return Err(format!(
                            "'{pair}' is not a wavelength:value pair (such as 400:0.5)"
                        ));
                    };
                    wavelengths.push(w);
                    values.push(v);
                }
                Spectrum::sampled(wavelengths, values)
            }
        }
    }

    /// A sampled spectrum, checked: two or more entries, wavelengths positive
    /// and strictly increasing, values finite and non-negative.
    pub fn sampled(wavelengths: Vec<f64>, values: Vec<f64>) -> Result<Spectrum, String> {
        if wavelengths.len() != values.len() {
            return Err(format!(
                "has {} wavelengths but {} values",
                wavelengths.len(),
                values.len()
            ));
        }
        if wavelengths.len() < 2 {
            return Err(format!(
                "has {} wavelength:value pair(s); a sampled spectrum needs at least two",
                wavelengths.len()
            ));
        }
        for (i, (&w, &v)) in wavelengths.iter().zip(&values).enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(format!(
                    "wavelength {w} (entry {}) must be a positive number of nanometres",
                    i + 1
                ));
            }
            if !v.is_finite() {
                return Err(format!("value {v} at {w} nm is not finite"));
            }
            if v < 0.0 {
                return Err(format!("value {v} at {w} nm is negative"));
            }
            if i > 0 && w <= wavelengths[i - 1] {
                return Err(format!(
                    "wavelengths must increase, but {w} follows {} (entry {})",
                    wavelengths[i - 1],
                    i + 1
                ));
            }
        }
        Ok(Spectrum::Sampled {
            wavelengths,
            values,
        })
    }

    /// Mitsuba's `regular` spectrum: `values` (comma or space separated)
    /// evenly spaced from `min` to `max` nm.
    pub fn regular(values: &str, min: f64, max: f64) -> Result<Spectrum, String> {
        let values = number_list(values, "values")?;
        if values.len() < 2 {
            return Err("a regular spectrum needs at least two values".into());
        }
        if !(min.is_finite() && max.is_finite() && 0.0 < min && min < max) {
            return Err(format!(
                "wavelength_min {min} and wavelength_max {max} must be positive with min < max"
            ));
        }
        let step = (max - min) / (values.len() - 1) as f64;
        let wavelengths = (0..values.len()).map(|i| min + step * i as f64).collect();
        Spectrum::sampled(wavelengths, values)
    }

    /// Mitsuba's `irregular` spectrum: separate `wavelengths` and `values` lists.
    pub fn irregular(wavelengths: &str, values: &str) -> Result<Spectrum, String> {
        Spectrum::sampled(
            number_list(wavelengths, "wavelengths")?,
            number_list(values, "values")?,
        )
    }

    /// A spectrum file (`.spd`): one `wavelength value` pair per line,
    /// `#` starting a comment.
    pub fn from_spd(text: &str) -> Result<Spectrum, String> {
        let mut wavelengths = Vec::new();
        let mut values = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .collect();
            let parsed = match fields.as_slice() {
                [w, v] => parse_number(w).zip(parse_number(v)),
                _ => None,
            };
            let Some((w, v)) = parsed else {
                return Err(format!(
                    "line {}: '{line}' is not 'wavelength value'",
                    i + 1
                ));
            };
            wavelengths.push(w);
            values.push(v);
        }
        Spectrum::sampled(wavelengths, values)
    }

    /// A black body at `temperature` kelvin over `[min, max]` nm.
    pub fn blackbody(temperature: f64, min: f64, max: f64) -> Result<Spectrum, String> {
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(format!("temperature {temperature} K must be positive"));
        }
        if !(min.is_finite() && max.is_finite() && 0.0 < min && min < max) {
            return Err(format!(
                "wavelength_min {min} and wavelength_max {max} must be positive with min < max"
            ));
        }
        Ok(Spectrum::Blackbody {
            temperature,
            min,
            max,
        })
    }

    /// The spectrum's value at `w` nm, or `None` outside its range (Mitsuba
    /// skips such points: they add nothing).
    fn at(&self, w: f64) -> Option<f64> {
        match self {
            Spectrum::Uniform(v) => Some(*v),
            Spectrum::Sampled {
                wavelengths,
                values,
            } => {
                let (first, last) = (wavelengths[0], wavelengths[wavelengths.len() - 1]);
                if w < first || w > last {
                    return None;
                }
                // The last interval starting at or before w (the final node ends the last one).
                let i = wavelengths
                    .partition_point(|&x| x <= w)
                    .saturating_sub(1)
                    .min(wavelengths.len() - 2);
                let (w0, w1, v0, v1) =
                    (wavelengths[i], wavelengths[i + 1], values[i], values[i + 1]);
                Some(((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1))
            }
            Spectrum::Blackbody {
                temperature,
                min,
                max,
            } => {
                if w < *min || w > *max {
                    return None;
                }
                Some(planck(w, *temperature))
            }
        }
    }

    /// The linear sRGB Mitsuba's RGB variants use for this spectrum in `role`.
    pub fn to_srgb(&self, role: Role) -> Converted {
        let rgb = match (self, role) {
            (Spectrum::Uniform(v), Role::Emission) => xyz_to_srgb([*v, *v, *v]),
            (Spectrum::Uniform(v), _) => [*v, *v, *v],
            (_, role) => xyz_to_srgb(self.xyz(role != Role::Emission)),
        };
        let raw = Vec3::new(rgb[0] as f32, rgb[1] as f32, rgb[2] as f32);
        let bounded = role == Role::Reflectance && !matches!(self, Spectrum::Uniform(_));
        let out = if bounded {
            raw.clamp(Vec3::ZERO, Vec3::ONE)
        } else if matches!(self, Spectrum::Uniform(_)) {
            raw
        } else {
            raw.max(Vec3::ZERO)
        };
        Converted {
            rgb: out,
            clamped_from: (out != raw).then_some(raw),
        }
    }

    /// CIE XYZ by Mitsuba's rule: 1000 points over 360-830 nm, the
    /// spectrum times the observer (times D65 when `d65`).
    fn xyz(&self, d65: bool) -> [f64; 3] {
        let mut xyz = [0.0f64; 3];
        for i in 0..STEPS {
            let w = CIE_MIN + (i as f64 / (STEPS - 1) as f64) * (CIE_MAX - CIE_MIN);
            let Some(v) = self.at(w) else {
                continue;
            };
            let [x, y, z, d] = cie_at(w);
            let weight = v * if d65 { d * D65_NORMALIZATION } else { 1.0 };
            xyz[0] += x * weight;
            xyz[1] += y * weight;
            xyz[2] += z * weight;
        }
        let scale = (CIE_MAX - CIE_MIN) * CIE_Y_NORMALIZATION / STEPS as f64;
        xyz.map(|c| c * scale)
    }
}

/// The CIE table linearly interpolated at `w` nm (zero outside 360-830).
pub(super) fn cie_at(w: f64) -> [f64; 4] {
    if !(CIE_MIN..=CIE_MAX).contains(&w) {
        return [0.0; 4];
    }
    let n = CIE_TABLE.len();
    let t = (w - CIE_MIN) * ((n - 1) as f64 / (CIE_MAX - CIE_MIN));
    let i0 = (t as usize).min(n - 2);
    let f = t - i0 as f64;
    let (a, b) = (CIE_TABLE[i0], CIE_TABLE[i0 + 1]);
    [0, 1, 2, 3].map(|k| (1.0 - f) * a[k] + f * b[k])
}

/// Linear sRGB (Rec. 709 primaries, D65 white) from CIE XYZ, with the matrix Mitsuba uses.
pub(super) fn xyz_to_srgb(xyz: [f64; 3]) -> [f64; 3] {
    const M: [[f64; 3]; 3] = [
        [3.240479, -1.537150, -0.498535],
        [-0.969256, 1.875991, 0.041556],
        [0.055648, -0.204043, 1.057311],
    ];
    M.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
}

/// Planck's law at `w` nm and `temperature` K, in W m^-2 sr^-1 nm^-1.
fn planck(w: f64, temperature: f64) -> f64 {
    let lambda = w * 1e-9;
    let c0 = 2.0 * PLANCK * LIGHT_SPEED * LIGHT_SPEED;
    let c1 = PLANCK * LIGHT_SPEED / BOLTZMANN;
    1e-9 * c0 / (lambda.powi(5) * ((c1 / (lambda * temperature)).exp_m1()))
}

/// A finite number, or `None`.
fn parse_number(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Numbers separated by commas and/or whitespace.
fn number_list(text: &str, what: &str) -> Result<Vec<f64>, String> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| parse_number(s).ok_or_else(|| format!("'{s}' in '{what}' is not a finite number")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rgb(s: &Spectrum, role: Role) -> Vec3 {
        s.to_srgb(role).rgb
    }

    #[test]
    fn flat_reflectance_of_one_is_white() {
        // Mitsuba's 1000-point sum over 360-830 nm stands for an integral of
        // 999 intervals, so a flat spectrum comes out 0.1% low: kept, as Mitsuba has it.
        let s = Spectrum::sampled(vec![360.0, 830.0], vec![1.0, 1.0]).unwrap();
        let c = rgb(&s, Role::Reflectance);
        assert!((c - Vec3::splat(0.999)).abs().max_element() < 2e-3, "{c}");
    }

    #[test]
    fn uniform_emission_is_purple_and_uniform_reflectance_grey() {
        let u = Spectrum::Uniform(2.0);
        assert_eq!(rgb(&u, Role::Reflectance), Vec3::splat(2.0));
        let e = rgb(&u, Role::Emission);
        assert!(
            (e - 2.0 * Vec3::new(1.204794, 0.948291, 0.908916))
                .abs()
                .max_element()
                < 1e-5,
            "{e}"
        );
    }

    #[test]
    fn outside_the_given_range_adds_nothing() {
        let narrow = Spectrum::parse("500:1, 600:1").unwrap();
        let wide = Spectrum::parse("360:1, 830:1").unwrap();
        let (n, w) = (rgb(&narrow, Role::Emission), rgb(&wide, Role::Emission));
        assert!(n.max_element() < w.max_element() && n.min_element() >= 0.0);
    }

    #[test]
    fn interpolation_is_linear_between_nodes() {
        let s = Spectrum::parse("400:0 , 500:1\t600:0").unwrap();
        assert_eq!(s.at(450.0), Some(0.5));
        assert_eq!(s.at(600.0), Some(0.0));
        assert_eq!(s.at(399.0), None);
        assert_eq!(s.at(601.0), None);
        let t = cie_at(362.5);
        assert!((t[1] - 0.5 * (3.917e-06 + 6.965e-06)).abs() < 1e-12);
        assert_eq!(cie_at(831.0), [0.0; 4]);
    }

    #[test]
    fn hot_black_bodies_are_bluer() {
        let warm = rgb(
            &Spectrum::blackbody(2700.0, 360.0, 830.0).unwrap(),
            Role::Emission,
        );
        let cool = rgb(
            &Spectrum::blackbody(9000.0, 360.0, 830.0).unwrap(),
            Role::Emission,
        );
        assert!(
            warm.x > warm.z && cool.z / cool.x > warm.z / warm.x,
            "{warm} {cool}"
        );
    }

    #[test]
    fn bad_spectra_say_what_is_wrong() {
        let e = |t: &str| Spectrum::parse(t).unwrap_err();
        assert!(e("500:0.1, 400:0.2").contains("must increase"));
        assert!(e("500:0.1").contains("at least two"));
        assert!(e("400:0.1, 500:-0.2").contains("negative"));
        assert!(e("400:0.1, 500:abc").contains("not a wavelength:value pair"));
        assert!(e("garbage").contains("neither a number"));
        assert!(e("  ").contains("empty"));
        assert!(e("400:0.1, 400:0.3").contains("must increase"));
        assert!(e("-400:0.1, 500:0.3").contains("positive"));
        assert!(e("400:inf, 500:0.3").contains("not a wavelength:value pair"));
        assert!(Spectrum::regular("0.1", 400.0, 700.0).is_err());
        assert!(Spectrum::regular("0.1 0.2", 700.0, 400.0).is_err());
        assert!(Spectrum::irregular("400, 500", "0.1")
            .unwrap_err()
            .contains("2 wavelengths but 1"));
        assert!(Spectrum::blackbody(-5.0, 360.0, 830.0).is_err());
        assert!(Spectrum::from_spd("# c\n400 0.1\n500\n")
            .unwrap_err()
            .contains("line 3"));
        assert!(Spectrum::from_spd("400 0.1 # a\n\n500 0.2\n").is_ok());
    }

    proptest::proptest! {
        /// Any text parses to a spectrum or a message, and any spectrum
        /// converts without panicking, in every role.
        #[test]
        fn any_text_parses_or_says_why(text in "[0-9:., e+-]{0,40}|\\PC{0,20}") {
            match Spectrum::parse(&text) {
                Ok(s) => {
                    for role in [Role::Reflectance, Role::Unbounded, Role::Emission] {
                        let _ = s.to_srgb(role);
                    }
                }
                Err(m) => proptest::prop_assert!(!m.is_empty()),
            }
        }

        #[test]
        fn any_pairs_convert_or_are_refused(
            pairs in proptest::collection::vec((-1e3f64..2e3, -1.0f64..1e30), 0..8),
            temperature in -10.0f64..1e9,
        ) {
            let (w, v): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            if let Ok(s) = Spectrum::sampled(w, v) {
                let c = s.to_srgb(Role::Emission).rgb;
                proptest::prop_assert!(c.min_element() >= 0.0 || c.is_nan());
            }
            if let Ok(b) = Spectrum::blackbody(temperature, 360.0, 830.0) {
                let _ = b.to_srgb(Role::Emission);
            }
        }
    }

    #[test]
    fn out_of_gamut_is_clamped_and_reported() {
        // A narrow green line lies outside sRGB: red goes negative.
        let s = Spectrum::parse("515:0, 520:1, 525:0").unwrap();
        let c = s.to_srgb(Role::Reflectance);
        assert!(c.clamped_from.is_some_and(|raw| raw.x < 0.0), "{c:?}");
        assert!(c.rgb.min_element() >= 0.0 && c.rgb.max_element() <= 1.0);
        let e = Spectrum::parse("515:0, 520:100, 525:0")
            .unwrap()
            .to_srgb(Role::Emission);
        assert!(e.rgb.x == 0.0 && e.rgb.y > 1.0);
    }
}
