//! The field file's lights section (format version 4): the point, spot and
//! directional lights and the environment, encoded into one byte block and
//! checked in full when read back.

use super::block::{In, Out};
use crate::scene::lights::{Environment, Light, Lights, Sky, Spot};
use crate::scene::texture::{Bitmap, Filter, Wrap};
use glam::Mat3;

/// Encodes the lights section (without the length the file puts before it).
pub fn encode(lights: &Lights) -> Vec<u8> {
    let mut o = Out(Vec::new());
    o.u32(lights.delta.len() as u32);
    for light in &lights.delta {
        match light {
            Light::Point {
                position,
                intensity,
            } => {
                o.u32(0);
                o.f32s(&position.to_array());
                o.f32s(&intensity.to_array());
            }
            Light::Spot(s) => {
                o.u32(1);
                o.f32s(&s.position.to_array());
                o.f32s(&s.to_local.to_cols_array());
                o.f32s(&s.intensity.to_array());
                o.f32s(&[s.cutoff, s.beam_width]);
            }
            Light::Directional {
                direction,
                irradiance,
            } => {
                o.u32(2);
                o.f32s(&direction.to_array());
                o.f32s(&irradiance.to_array());
            }
        }
    }
    match &lights.environment {
        None => o.u32(0),
        Some(env) => {
            match &env.sky {
                Sky::Constant(radiance) => {
                    o.u32(1);
                    o.f32s(&env.to_local.to_cols_array());
                    o.f32s(&radiance.to_array());
                }
                Sky::Map { image, scale } => {
                    o.u32(2);
                    o.f32s(&env.to_local.to_cols_array());
                    o.f32s(&[*scale]);
                    o.u32(image.width);
                    o.u32(image.height);
                    for t in &image.texels {
                        o.f32s(&t.to_array());
                    }
                }
            };
        }
    }
    o.0
}

fn read_mat3(r: &mut In) -> Result<Mat3, String> {
    let mut c = [0.0f32; 9];
    for v in &mut c {
        *v = r.f32()?;
    }
    Ok(Mat3::from_cols_array(&c))
}

fn read_light(r: &mut In, index: usize) -> Result<Light, String> {
    let light = match r.u32()? {
        0 => Light::Point {
            position: r.vec3()?,
            intensity: r.vec3()?,
        },
        1 => Light::Spot(Spot {
            position: r.vec3()?,
            to_local: read_mat3(r)?,
            intensity: r.vec3()?,
            cutoff: r.f32()?,
            beam_width: r.f32()?,
        }),
        2 => Light::Directional {
            direction: r.vec3()?,
            irradiance: r.vec3()?,
        },
        k => return Err(format!("light {index}: unknown kind {k}")),
    };
    light.check().map_err(|e| format!("light {index}: {e}"))?;
    Ok(light)
}

fn read_environment(r: &mut In) -> Result<Option<Environment>, String> {
    let kind = r.u32()?;
    if kind == 0 {
        return Ok(None);
    }
    let to_local = read_mat3(r)?;
    let sky = match kind {
        1 => Sky::Constant(r.vec3()?),
        2 => {
            let scale = r.f32()?;
            let (width, height) = (r.u32()?, r.u32()?);
            let texels = width as u64 * height as u64;
            if texels == 0 || texels.saturating_mul(12) > r.left() as u64 {
                return Err(format!(
                    "the environment's {width} x {height} map does not fit the bytes left"
                ));
            }
            let texels = (0..texels).map(|_| r.vec3()).collect::<Result<_, _>>()?;
            let image = Bitmap::new(width, height, texels, Filter::Bilinear, Wrap::Repeat);
            Sky::Map { image, scale }
        }
        k => return Err(format!("unknown environment kind {k}")),
    };
    let env = Environment::new(sky, to_local);
    env.check()?;
    Ok(Some(env))
}

/// Decodes a lights section; every count, kind and number is checked.
pub fn decode(bytes: &[u8]) -> Result<Lights, String> {
    let mut r = In::new(bytes, "lights");
    let count = r.count(28, "lights")?;
    let delta = (0..count)
        .map(|i| read_light(&mut r, i))
        .collect::<Result<Vec<_>, _>>()?;
    let environment = read_environment(&mut r)?;
    r.finish()?;
    Ok(Lights { delta, environment })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn lights_read_back_as_written_and_damage_is_refused() {
        let image = Bitmap::new(
            4,
            3,
            (0..12).map(|i| Vec3::splat(i as f32)).collect(),
            Filter::Bilinear,
            Wrap::Repeat,
        );
        let lights = Lights {
            delta: vec![
                Light::Point {
                    position: Vec3::new(1.0, 2.0, 3.0),
                    intensity: Vec3::new(4.0, 5.0, 6.0),
                },
                Light::Spot(Spot {
                    position: Vec3::ONE,
                    to_local: Mat3::from_rotation_x(0.3),
                    intensity: Vec3::splat(2.0),
                    cutoff: 0.4,
                    beam_width: 0.3,
                }),
                Light::Directional {
                    direction: Vec3::NEG_Y,
                    irradiance: Vec3::splat(3.0),
                },
            ],
            environment: Some(Environment::new(
                Sky::Map { image, scale: 2.0 },
                Mat3::from_rotation_y(1.0),
            )),
        };
        let bytes = encode(&lights);
        assert_eq!(decode(&bytes).unwrap(), lights);
        assert_eq!(
            decode(&encode(&Lights::default())).unwrap(),
            Lights::default()
        );
        for cut in [0, 3, bytes.len() / 2, bytes.len() - 1] {
            assert!(decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).unwrap_err().contains("after its end"));
        let mut bad_kind = bytes.clone();
        bad_kind[4] = 9;
        assert!(decode(&bad_kind).unwrap_err().contains("unknown kind"));
    }
}
