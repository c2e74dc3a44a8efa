//! The `<shape>` mapping: analytic shapes and mesh files placed in the world, and each shape's BSDF, emitter and textures.

use super::parse::{attr, required_attr, Props, Src, Xform};
use super::{bsdf::BsdfInfo, mesh, parse, spectrum, texture};
use super::{Loader, MitsubaError, Named};
use crate::scene::{Material, Object, Shape};
use glam::{Mat4, Vec3};
use roxmltree::Node;

impl Loader<'_> {
    /// Maps a `<shape>`; returns the objects it added (none if dropped).
    pub(super) fn shape<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<Vec<Object>, MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let place = src.place(node);
        let what = format!("<shape type=\"{ty}\">");
        let props = Props::parse(src, &self.params, node)?;
        let id = attr(src, &self.params, node, "id")?;
        let (xf, xf_node) = props.transform(src, "to_world")?;
        let xf_at = |n: Option<Node>| n.map(|n| src.place(n)).unwrap_or_else(|| place.clone());
        if !xf.is_affine() {
            return Err(MitsubaError::Invalid {
                place: xf_at(xf_node),
                message: format!(
                    "to_world of {what} is projective; shapes need an affine transform"
                ),
            });
        }
        let det = xf.linear().determinant();
        if !(det.is_finite() && det.abs() > 1e-12) {
            return Err(MitsubaError::Invalid {
                place: xf_at(xf_node),
                message: format!("to_world of {what} is singular (determinant {det})"),
            });
        }
        let flip = props.boolean(src, "flip_normals", false)?;
        let mut vertex_uvs = Vec::new();
        let mut name = id
            .clone()
            .unwrap_or_else(|| format!("{ty}{}", self.objects.len()));
        let shape = match ty.as_str() {
            "rectangle" => {
                let o = xf.point(Vec3::new(-1.0, -1.0, 0.0));
                let mut u = xf.point(Vec3::new(1.0, -1.0, 0.0)) - o;
                let mut v = xf.point(Vec3::new(-1.0, 1.0, 0.0)) - o;
                if (det < 0.0) != flip {
                    std::mem::swap(&mut u, &mut v);
                }
                Shape::Rectangle {
                    origin: o,
                    edge_u: u,
                    edge_v: v,
                }
            }
            "sphere" => {
                let center = props
                    .point(src, "center")?
                    .map(|p| p.0)
                    .unwrap_or(Vec3::ZERO);
                let (radius, radius_node) = props
                    .float(src, "radius")?
                    .map(|(r, n)| (r, Some(n)))
                    .unwrap_or((1.0, None));
                if radius.is_nan() || radius <= 0.0 {
                    return Err(src.invalid(
                        radius_node.unwrap_or(node),
                        format!("sphere radius {radius} must be positive"),
                    ));
                }
                let l = xf.linear();
                let s = Vec3::new(l.x_axis.length(), l.y_axis.length(), l.z_axis.length());
                let mean = (s.x + s.y + s.z) / 3.0;
                let ortho = l.x_axis.dot(l.y_axis).abs()
                    + l.y_axis.dot(l.z_axis).abs()
                    + l.z_axis.dot(l.x_axis).abs();
                if (s.max_element() - s.min_element()) > 1e-4 * mean || ortho > 1e-4 * mean * mean {
                    self.approximate(
                        &xf_at(xf_node),
                        &what,
                        &format!("has a non-uniform scale or shear in to_world (axis scales {s})"),
                        &format!("a sphere of the mean scale {mean}"),
                    )?;
                }
                if flip {
                    self.approximate(
                        &place,
                        &what,
                        "has flip_normals (an inward-facing sphere)",
                        "an outward-facing sphere",
                    )?;
                }
                Shape::Sphere {
                    center: xf.point(center),
                    radius: radius * mean,
                }
            }
            "disk" => Shape::Mesh(self.place_mesh(mesh::disk(), &xf, flip, true)),
            "cube" => Shape::Mesh(self.place_mesh(mesh::cube(), &xf, flip, false)),
            "cylinder" => {
                let p0 = props.point(src, "p0")?.map(|p| p.0).unwrap_or(Vec3::ZERO);
                let p1 = props.point(src, "p1")?.map(|p| p.0).unwrap_or(Vec3::Z);
                let (radius, rn) = props
                    .float(src, "radius")?
                    .map(|(r, n)| (r, Some(n)))
                    .unwrap_or((1.0, None));
                let axis = p1 - p0;
                if radius.is_nan() || radius <= 0.0 || axis.length() == 0.0 {
                    return Err(src.invalid(
                        rn.unwrap_or(node),
                        format!("cylinder needs radius > 0 (got {radius}) and p0 != p1"),
                    ));
                }
                let (mut a, mut b) = axis.normalize().any_orthonormal_pair();
                if a.cross(b).dot(axis) < 0.0 {
                    std::mem::swap(&mut a, &mut b);
                }
                let local = Mat4::from_cols(
                    (a * radius).extend(0.0),
                    (b * radius).extend(0.0),
                    axis.extend(0.0),
                    p0.extend(1.0),
                );
                let full = Xform {
                    matrix: xf.matrix * local,
                    lookat_distance: None,
                };
                Shape::Mesh(self.place_mesh(mesh::cylinder(), &full, flip, true))
            }
            "obj" | "ply" => {
                let (file, file_node) = props.string(src, "filename")?.ok_or_else(|| {
                    src.invalid(node, format!("{what} needs a 'filename' string"))
                })?;
                let path = src.dir.join(&file);
                let mesh_err = |message: String| MitsubaError::Mesh {
                    place: src.place(file_node),
                    file: path.display().to_string(),
                    message,
                };
                let (mut m, uvs) = if ty == "obj" {
                    mesh::load_obj(&path)
                } else {
                    mesh::load_ply(&path)
                }
                .map_err(mesh_err)?;
                vertex_uvs = uvs;
                let face_normals = props.boolean(src, "face_normals", false)?;
                if face_normals {
                    m.normals = None;
                }
                let mut m = self.place_mesh(m, &xf, flip, false);
                let degenerate: Vec<usize> = (0..m.triangles.len())
                    .filter(|&t| mesh::is_degenerate(&m, t))
                    .collect();
                if let Some(&first) = degenerate.first() {
                    if !self.options.approximate {
                        return Err(mesh_err(format!(
                            "{} degenerate (zero-area) triangle(s), the first is face {} (--approximate drops them)",
                            degenerate.len(),
                            first + 1
                        )));
                    }
                    self.warnings.push(format!(
                        "{}: mesh file '{}': {} degenerate (zero-area) triangle(s) dropped",
                        src.place(file_node),
                        path.display(),
                        degenerate.len()
                    ));
                    let mut t = 0;
                    m.triangles.retain(|_| {
                        t += 1;
                        !degenerate.contains(&(t - 1))
                    });
                    if m.triangles.is_empty() {
                        return Err(mesh_err("every triangle is degenerate".into()));
                    }
                }
                if m.normals.is_none() && !face_normals {
                    m.compute_smooth_normals();
                }
                if id.is_none() {
                    name = file.clone();
                }
                Shape::Mesh(m)
            }
            other => {
                self.approximate(
                    &place,
                    &what,
                    &format!("is a shape plugin '{other}' that vlf does not support"),
                    "nothing (it is dropped)",
                )?;
                return Ok(Vec::new());
            }
        };
        let material = self.shape_material(src, node, &props, &shape, &what)?;
        self.warn_unused(src, &props);
        let textures = if material.maps.any() {
            let (t, uvs) = Self::object_textures(material.maps, &ty, &xf, &shape, vertex_uvs);
            (Some(t), uvs)
        } else {
            (None, Vec::new())
        };
        let object = Object {
            name,
            shape,
            material: material.material,
            two_sided: material.two_sided,
        };
        if let Some(id) = id {
            self.define(src, node, id, Named::Shape(vec![self.objects.len()]))?;
        }
        self.objects.push(object.clone());
        self.object_textures.push(textures);
        self.object_places.push(place);
        Ok(vec![object])
    }

    /// The BSDF and emission of a shape from its nested elements.
    fn shape_material<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
        props: &Props<'a, 'i>,
        shape: &Shape,
        what: &str,
    ) -> Result<BsdfInfo, MitsubaError> {
        let mut bsdf: Option<BsdfInfo> = None;
        let mut emission: Option<Vec3> = None;
        let mut set_bsdf = |b: BsdfInfo, at: Node| -> Result<(), MitsubaError> {
            if bsdf.replace(b).is_some() {
                return Err(src.invalid(at, format!("{what} has more than one BSDF")));
            }
            Ok(())
        };
        for child in &props.children {
            let tag = child.tag_name().name();
            match tag {
                "bsdf" => set_bsdf(self.bsdf(src, *child)?, *child)?,
                "ref" => {
                    let id = required_attr(src, &self.params, *child, "id")?;
                    set_bsdf(self.bsdf_by_id(src, *child, &id)?, *child)?
                }
                "emitter" => {
                    let ty = required_attr(src, &self.params, *child, "type")?;
                    if ty != "area" {
                        return Err(src.invalid(
                            *child,
                            format!(
                                "only an 'area' emitter can be attached to a shape, not '{ty}'"
                            ),
                        ));
                    }
                    let ep = Props::parse(src, &self.params, *child)?;
                    let radiance =
                        self.color(src, &ep, "radiance", 1.0, spectrum::Role::Emission)?;
                    self.warn_unused(src, &ep);
                    if emission.replace(radiance).is_some() {
                        return Err(
                            src.invalid(*child, format!("{what} has more than one emitter"))
                        );
                    }
                }
                "medium" | "sensor" => {
                    self.approximate(
                        &src.place(*child),
                        &format!("<{tag}> inside {what}"),
                        "is not supported by vlf",
                        "nothing (it is dropped)",
                    )?;
                }
                other => {
                    return Err(
                        src.invalid(*child, format!("<{other}> is not allowed inside {what}"))
                    )
                }
            }
        }
        for p in &props.props {
            if let parse::Value::Ref(id) = &p.value {
                let _ = props.get(&p.name);
                match self.named.get(id) {
                    Some(Named::Bsdf(_)) => {
                        let b = self.bsdf_by_id(src, p.node, id)?;
                        set_bsdf(b, p.node)?;
                    }
                    Some(Named::Other(_)) => {
                        self.approximate(
                            &src.place(p.node),
                            &format!("<ref name=\"{}\">", p.name),
                            "refers to a medium",
                            "nothing (it is dropped)",
                        )?;
                    }
                    Some(other) => {
                        return Err(src.invalid(
                            p.node,
                            format!("'{id}' is a {}, not usable inside {what}", other.kind()),
                        ))
                    }
                    None => {
                        return Err(src.invalid(
                            p.node,
                            format!("no object with id '{id}' is defined before this point"),
                        ))
                    }
                }
            }
        }
        let mut info = bsdf.unwrap_or(BsdfInfo {
            material: Material::default(),
            two_sided: false,
            maps: texture::Maps::NONE,
        });
        if let Some(e) = emission {
            info.material.emission = e;
            if info.two_sided && !matches!(shape, Shape::Sphere { .. }) && e.max_element() > 0.0 {
                self.approximate(
                    &src.place(node),
                    what,
                    "is a two-sided emitter (Mitsuba's area lights emit from the front only)",
                    "emission from both sides",
                )?;
            }
        }
        Ok(info)
    }

    /// Moves a mesh into the world: positions by `M`, normals by `M^-T`, then `flip_normals`.
    /// `frame_oriented` shapes (disk, cylinder) also reverse the winding under a mirroring transform.
    fn place_mesh(
        &self,
        mut m: crate::scene::Mesh,
        xf: &Xform,
        flip: bool,
        frame_oriented: bool,
    ) -> crate::scene::Mesh {
        for p in &mut m.positions {
            *p = xf.point(*p);
        }
        let nm = xf.normal_matrix();
        let sign = if flip { -1.0 } else { 1.0 };
        if let Some(normals) = m.normals.as_mut() {
            for n in normals.iter_mut() {
                *n = (nm * *n).normalize_or_zero() * sign;
            }
        }
        let mirrored = xf.linear().determinant() < 0.0;
        if flip != (frame_oriented && mirrored) {
            for t in &mut m.triangles {
                t.swap(1, 2);
            }
        }
        m
    }
}
