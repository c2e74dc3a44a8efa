//! The `<sensor>` mapping: cameras onto vlf views, and their `<film>` and `<rfilter>`.

use super::parse::{attr, required_attr, Props, Src, Xform};
use super::{Loader, MitsubaError, Place};
use crate::scene::{FovAxis, View};
use glam::Vec3;
use roxmltree::Node;

impl Loader<'_> {
    /// Maps a `<sensor>` onto a view.
    pub(super) fn sensor<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(), MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let place = src.place(node);
        let what = format!("<sensor type=\"{ty}\">");
        let props = Props::parse(src, &self.params, node)?;
        if ty != "perspective" && ty != "thinlens" {
            return self.approximate(
                &place,
                &what,
                &format!("is a '{ty}' sensor; vlf views are perspective or thin-lens cameras"),
                "nothing (it is dropped)",
            );
        }
        let (xf, xf_node) = props.transform(src, "to_world")?;
        let xf_place = xf_node
            .map(|n| src.place(n))
            .unwrap_or_else(|| place.clone());
        props.ignore(&[
            "near_clip",
            "shutter_open",
            "shutter_close",
            "srf",
            "principal_point_offset_x",
            "principal_point_offset_y",
        ]);
        let far_clip = props.float(src, "far_clip")?.map(|f| f.0).unwrap_or(1e4);
        let (width, height) = self.sensor_film(src, &props, &what)?;
        let (fov_deg, fov_axis) = field_of_view(src, node, &props)?;
        let (forward, up) = self.camera_frame(&xf, &xf_place, &what)?;
        let (aperture_radius, focus_distance) = if ty == "thinlens" {
            let (a, an) = props
                .float(src, "aperture_radius")?
                .ok_or_else(|| src.invalid(node, "a thinlens sensor needs 'aperture_radius'"))?;
            if a.is_nan() || a < 0.0 {
                return Err(src.invalid(an, format!("aperture_radius {a} must be >= 0")));
            }
            (a, focus_distance(src, &props, far_clip)?)
        } else {
            let f = focus_distance(src, &props, xf.lookat_distance.unwrap_or(1.0))?;
            (0.0, f)
        };
        self.warn_unused(src, &props);

        let name = match attr(src, &self.params, node, "id")? {
            Some(id) => id,
            None => format!("view{}", self.views.len()),
        };
        self.views.push(View {
            name,
            origin: xf.point(Vec3::ZERO),
            forward,
            up,
            fov_deg,
            fov_axis,
            width,
            height,
            aperture_radius,
            focus_distance,
        });
        self.view_places.push(place);
        Ok(())
    }

    /// The resolution of a sensor's `<film>` (768 x 576 without one); other children
    /// but a `<sampler>` are dropped when approximating.
    fn sensor_film<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        props: &Props<'a, 'i>,
        what: &str,
    ) -> Result<(u32, u32), MitsubaError> {
        let (mut width, mut height) = (768u32, 576u32);
        let mut films = 0;
        for child in &props.children {
            match child.tag_name().name() {
                "film" => {
                    films += 1;
                    if films > 1 {
                        return Err(src.invalid(*child, format!("{what} has more than one <film>")));
                    }
                    (width, height) = self.film(src, *child)?;
                }
                "sampler" => {}
                other => {
                    self.approximate(
                        &src.place(*child),
                        &format!("<{other}> inside {what}"),
                        "is not supported by vlf",
                        "nothing (it is dropped)",
                    )?;
                }
            }
        }
        Ok((width, height))
    }

    /// The camera's forward and up directions from its `to_world` (affine and not singular);
    /// scale, shear or mirroring are refused, or dropped when approximating.
    fn camera_frame(
        &mut self,
        xf: &Xform,
        xf_place: &Place,
        what: &str,
    ) -> Result<(Vec3, Vec3), MitsubaError> {
        if !xf.is_affine() {
            return Err(MitsubaError::Invalid {
                place: xf_place.clone(),
                message: format!(
                    "to_world of {what} is projective; a camera needs a rigid transform"
                ),
            });
        }
        let l = xf.linear();
        let (x, y, z) = (l.x_axis, l.y_axis, l.z_axis);
        let forward = z.normalize_or_zero();
        let up = (y - forward * y.dot(forward)).normalize_or_zero();
        if forward == Vec3::ZERO || up == Vec3::ZERO {
            return Err(MitsubaError::Invalid {
                place: xf_place.clone(),
                message: format!("to_world of {what} is singular"),
            });
        }
        let lengths = Vec3::new(x.length(), y.length(), z.length());
        let shear = x.dot(y).abs() + y.dot(z).abs() + z.dot(x).abs();
        if (lengths - Vec3::ONE).abs().max_element() > 1e-3 || shear > 1e-3 {
            self.approximate(
                xf_place,
                what,
                &format!("has scale or shear in to_world (axis lengths {lengths}), which Mitsuba refuses for cameras"),
                "its orthonormalised rotation",
            )?;
        }
        if forward.cross(up).dot(x) > 0.0 {
            self.approximate(
                xf_place,
                what,
                "has a mirroring to_world (the image would be flipped left to right)",
                "the unmirrored camera",
            )?;
        }
        Ok((forward, up))
    }

    /// Reads a `<film>`: its resolution.
    fn film<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(u32, u32), MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let props = Props::parse(src, &self.params, node)?;
        let what = props.what.clone();
        if ty != "hdrfilm" {
            self.approximate(
                &src.place(node),
                &what,
                &format!("is a '{ty}' film"),
                "an hdrfilm of the same size",
            )?;
        }
        props.ignore(&[
            "pixel_format",
            "component_format",
            "file_format",
            "banner",
            "high_quality_edges",
            "sample_border",
            "compensate",
        ]);
        let mut size = [768u32, 576];
        for (i, key) in ["width", "height"].iter().enumerate() {
            if let Some((v, n)) = props.integer(src, key)? {
                if !(1..=16384).contains(&v) {
                    return Err(src.invalid(n, format!("film {key} {v} must be 1..=16384")));
                }
                size[i] = v as u32;
            }
        }
        for key in [
            "crop_offset_x",
            "crop_offset_y",
            "crop_width",
            "crop_height",
        ] {
            if let Some(p) = props.get(key) {
                self.approximate(
                    &src.place(p.node),
                    &what,
                    &format!("has '{key}' (a crop window)"),
                    "the whole image",
                )?;
            }
        }
        let mut filters = 0;
        for child in &props.children {
            if child.tag_name().name() != "rfilter" {
                return Err(src.invalid(
                    *child,
                    format!("<{}> is not allowed inside {what}", child.tag_name().name()),
                ));
            }
            filters += 1;
            if filters > 1 {
                return Err(src.invalid(*child, format!("{what} has more than one <rfilter>")));
            }
            self.rfilter(src, *child)?;
        }
        self.warn_unused(src, &props);
        Ok((size[0], size[1]))
    }

    /// Reads an `<rfilter>`. vlf's eye weighs the samples inside each pixel
    /// equally and no others: Mitsuba's `box`. The others (and Mitsuba's
    /// default, a Gaussian of standard deviation 0.5 px, when no `<rfilter>`
    /// is given) also spread each sample over the pixels around it; they are
    /// checked and read as a box, with a warning when written out.
    fn rfilter<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(), MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let props = Props::parse(src, &self.params, node)?;
        let positive = |key: &str, default: f32| -> Result<f32, MitsubaError> {
            match props.float(src, key)? {
                Some((v, n)) if !(v > 0.0 && v.is_finite()) => {
                    Err(src.invalid(n, format!("rfilter '{ty}' {key} {v} must be positive")))
                }
                Some((v, _)) => Ok(v),
                None => Ok(default),
            }
        };
        let reach = match ty.as_str() {
            "box" => None,
            "gaussian" => {
                let sd = positive("stddev", 0.5)?;
                Some(format!(
                    "a Gaussian of standard deviation {sd} px (to {} px)",
                    4.0 * sd
                ))
            }
            "tent" => Some(format!("a tent of radius {} px", positive("radius", 1.0)?)),
            "mitchell" | "catmullrom" => {
                props.ignore(&["B", "C"]);
                Some(format!("a cubic of radius 2 px ('{ty}')"))
            }
            "lanczos" => {
                let lobes = match props.integer(src, "lobes")? {
                    Some((l, n)) if !(1..=64).contains(&l) => {
                        return Err(src
                            .invalid(n, format!("rfilter 'lanczos' lobes {l} must lie in 1..=64")))
                    }
                    Some((l, _)) => l,
                    None => 3,
                };
                Some(format!("a Lanczos sinc of {lobes} lobes"))
            }
            other => {
                return Err(src.invalid(
                    node,
                    format!(
                        "unknown rfilter '{other}' (Mitsuba has box, tent, gaussian, \
                         mitchell, catmullrom, lanczos)"
                    ),
                ))
            }
        };
        if let Some(reach) = reach {
            self.warnings.push(format!(
                "{}: <rfilter type=\"{ty}\"> is {reach}; vlf weighs the samples inside each \
                 pixel equally (a box), so edges are up to a pixel sharper than Mitsuba's",
                src.place(node)
            ));
        }
        if let Some(child) = props.children.first() {
            return Err(src.invalid(
                *child,
                format!(
                    "<{}> is not allowed inside <rfilter>",
                    child.tag_name().name()
                ),
            ));
        }
        self.warn_unused(src, &props);
        Ok(())
    }
}

/// The field of view in degrees and its axis, from `fov` and `fov_axis` or from
/// `focal_length` (on the 36 x 24 mm diagonal; 50mm when neither is given).
fn field_of_view<'a, 'i>(
    src: &Src<'a, 'i>,
    node: Node<'a, 'i>,
    props: &Props<'a, 'i>,
) -> Result<(f32, FovAxis), MitsubaError> {
    let fov = props.float(src, "fov")?;
    let focal = props.string(src, "focal_length")?;
    let axis = props.string(src, "fov_axis")?;
    let fov_axis = match &axis {
        None => FovAxis::X,
        Some((a, an)) => fov_axis(src, a, *an)?,
    };
    match (fov, focal) {
        (Some(_), Some((_, n))) => {
            Err(src.invalid(n, "give either 'fov' or 'focal_length', not both"))
        }
        (Some((f, n)), None) => {
            if !(f > 0.0 && f < 180.0) {
                return Err(src.invalid(n, format!("fov {f} must lie in (0, 180) degrees")));
            }
            Ok((f, fov_axis))
        }
        (None, focal) => {
            let (text, at) = focal.unwrap_or(("50mm".into(), node));
            let mm = text
                .trim()
                .trim_end_matches("mm")
                .trim()
                .parse::<f32>()
                .ok()
                .filter(|f| *f > 0.0 && f.is_finite());
            let Some(mm) = mm else {
                return Err(src.invalid(at, format!("focal_length '{text}' must look like '50mm'")));
            };
            let diag = (36.0f32 * 36.0 + 24.0 * 24.0).sqrt();
            Ok((
                (diag / (2.0 * mm)).atan().to_degrees() * 2.0,
                FovAxis::Diagonal,
            ))
        }
    }
}

/// A `fov_axis` value (`x`, `y`, `diagonal`, `smaller`, `larger`, in any case).
fn fov_axis(src: &Src, a: &str, at: Node) -> Result<FovAxis, MitsubaError> {
    Ok(match a.to_ascii_lowercase().as_str() {
        "x" => FovAxis::X,
        "y" => FovAxis::Y,
        "diagonal" => FovAxis::Diagonal,
        "smaller" => FovAxis::Smaller,
        "larger" => FovAxis::Larger,
        _ => {
            return Err(src.invalid(
                at,
                format!("fov_axis '{a}' must be x, y, diagonal, smaller or larger"),
            ))
        }
    })
}

/// The `focus_distance` (> 0), or `default` when it is not given.
fn focus_distance(src: &Src, props: &Props, default: f32) -> Result<f32, MitsubaError> {
    match props.float(src, "focus_distance")? {
        Some((f, n)) if f.is_nan() || f <= 0.0 => {
            Err(src.invalid(n, format!("focus_distance {f} must be > 0")))
        }
        Some((f, _)) => Ok(f),
        None => Ok(default),
    }
}
