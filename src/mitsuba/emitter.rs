//! Mitsuba's emitters that are no surface (`point`, `spot`, `directional`,
//! `constant`, `envmap`) mapped onto [`crate::scene::lights`]; area emitters are
//! read with their shape in the parent module.

use super::parse::{Props, Src, Xform};
use super::spectrum::Role;
use super::{Loader, MitsubaError};
use crate::scene::lights::{Environment, Light, Sky, Spot};
use crate::scene::texture::Bitmap;
use glam::{Mat3, Vec3};
use roxmltree::Node;

impl Loader<'_> {
    /// Reads a top-level `<emitter>` of type `ty` into the scene's lights.
    pub(super) fn emitter<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        ty: &str,
    ) -> Result<(), MitsubaError> {
        let props = Props::parse(src, &self.params, node)?;
        // Mitsuba's share of the light samples: vlf samples every light.
        props.ignore(&["sampling_weight"]);
        let (xf, xf_node) = props.transform(src, "to_world")?;
        let light = match ty {
            "point" => self.point_light(src, node, &props, (&xf, xf_node))?,
            "spot" => self.spot_light(src, node, &props, &xf)?,
            "directional" => self.directional_light(src, node, &props, (&xf, xf_node))?,
            "constant" | "envmap" => {
                let sky = if ty == "constant" {
                    Sky::Constant(self.color(src, &props, "radiance", 1.0, Role::Emission)?)
                } else {
                    self.envmap(src, node, &props)?
                };
                let to_local = rotation(src, xf_node.unwrap_or(node), &xf)?;
                if let Some(first) = &self.environment_at {
                    return Err(src.invalid(
                        node,
                        format!("the scene already has an environment emitter, at {first}"),
                    ));
                }
                self.environment_at = Some(src.place(node));
                self.lights.environment = Some(Environment::new(sky, to_local));
                self.warn_unused(src, &props);
                return Ok(());
            }
            other => {
                self.approximate(
                    &src.place(node),
                    &format!("<emitter type=\"{other}\">"),
                    "is an emitter plugin vlf does not read (it reads area, point, spot, directional, constant and envmap)",
                    "nothing (it is dropped)",
                )?;
                props.ignore_all();
                return Ok(());
            }
        };
        self.warn_unused(src, &props);
        self.lights.delta.push(light);
        Ok(())
    }

    /// A `point` emitter (`intensity`, `position` or `to_world`).
    fn point_light<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        (xf, xf_node): (&Xform, Option<Node<'a, 'i>>),
    ) -> Result<Light, MitsubaError> {
        let position = match props.point(src, "position")? {
            Some((p, _)) if xf_node.is_some() => {
                return Err(src.invalid(
                    node,
                    format!("give either 'position' or 'to_world', not both ({p})"),
                ))
            }
            Some((p, _)) => p,
            None => xf.point(Vec3::ZERO),
        };
        Ok(Light::Point {
            position,
            intensity: self.color(src, props, "intensity", 1.0, Role::Emission)?,
        })
    }

    /// A `spot` emitter (`intensity`, `cutoff_angle`, `beam_width`, `to_world`).
    fn spot_light<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        xf: &Xform,
    ) -> Result<Light, MitsubaError> {
        let cutoff = self.scalar(src, props, "cutoff_angle", 20.0)?.0;
        let beam_width = self.scalar(src, props, "beam_width", 0.75 * cutoff)?;
        if !(cutoff > 0.0 && cutoff <= 180.0) {
            return Err(src.invalid(
                node,
                format!("cutoff_angle {cutoff} is outside (0, 180] degrees"),
            ));
        }
        if !(0.0..=cutoff).contains(&beam_width.0) {
            return Err(src.invalid(
                beam_width.1.unwrap_or(node),
                format!(
                    "beam_width {} is outside [0, cutoff_angle = {cutoff}] degrees",
                    beam_width.0
                ),
            ));
        }
        let to_local = invertible(src, node, xf)?;
        Ok(Light::Spot(Spot {
            position: xf.point(Vec3::ZERO),
            to_local,
            intensity: self.color(src, props, "intensity", 1.0, Role::Emission)?,
            cutoff: cutoff.to_radians(),
            beam_width: beam_width.0.to_radians(),
        }))
    }

    /// A `directional` emitter (`irradiance`, `direction` or `to_world`).
    fn directional_light<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        (xf, xf_node): (&Xform, Option<Node<'a, 'i>>),
    ) -> Result<Light, MitsubaError> {
        let direction = match props.point(src, "direction")? {
            Some((_, n)) if xf_node.is_some() => {
                return Err(src.invalid(n, "give either 'direction' or 'to_world', not both"))
            }
            Some((d, n)) => d
                .try_normalize()
                .ok_or_else(|| src.invalid(n, format!("direction {d} has no length")))?,
            None => xf.linear() * Vec3::Z,
        };
        let direction = direction
            .try_normalize()
            .ok_or_else(|| src.invalid(node, "to_world leaves the light no direction"))?;
        Ok(Light::Directional {
            direction,
            irradiance: self.color(src, props, "irradiance", 1.0, Role::Emission)?,
        })
    }

    /// An `envmap`'s image (`filename`, `scale`).
    fn envmap<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
    ) -> Result<Sky, MitsubaError> {
        let (file, file_node) = props
            .string(src, "filename")?
            .ok_or_else(|| src.invalid(node, "an envmap needs a 'filename'"))?;
        let (scale, scale_node) = self.scalar(src, props, "scale", 1.0)?;
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(src.invalid(
                scale_node.unwrap_or(node),
                format!("scale {scale} is not a finite non-negative number"),
            ));
        }
        props.ignore(&["mis_compensation", "filter_type"]);
        let path = src.dir.join(&file);
        let (width, height, texels) = Bitmap::read(&path, false).map_err(|message| {
            src.invalid(
                file_node,
                format!("envmap file '{}': {message}", path.display()),
            )
        })?;
        if width < 2 || height < 3 {
            return Err(src.invalid(
                file_node,
                format!(
                    "envmap file '{}' is {width} x {height}; an environment map needs at least 2 x 3 texels",
                    path.display()
                ),
            ));
        }
        let image = Bitmap::new(
            width,
            height,
            texels,
            crate::scene::texture::Filter::Bilinear,
            crate::scene::texture::Wrap::Repeat,
        );
        Ok(Sky::Map { image, scale })
    }
}

/// World to the light's frame of a `to_world` that must be invertible.
fn invertible(src: &Src, node: Node, xf: &Xform) -> Result<Mat3, MitsubaError> {
    let linear = xf.linear();
    if linear.determinant().abs() < 1e-12 || !linear.is_finite() {
        return Err(src.invalid(node, "to_world is not invertible"));
    }
    Ok(linear.inverse())
}

/// World to the environment's frame: `to_world`'s linear part, which must
/// be a rotation (possibly mirrored), as the map's directions are.
fn rotation(src: &Src, node: Node, xf: &Xform) -> Result<Mat3, MitsubaError> {
    let linear = xf.linear();
    if !(linear * linear.transpose()).abs_diff_eq(Mat3::IDENTITY, 1e-3) {
        return Err(src.invalid(
            node,
            "an environment's to_world must be a rotation (no scale or shear)",
        ));
    }
    Ok(linear.transpose())
}
