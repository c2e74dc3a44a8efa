//! The `<shape>` mapping: analytic shapes and mesh files placed in the world, and each shape's BSDF, emitter and textures.

use super::parse::{attr, required_attr, Props, Src, Xform};
use super::{bsdf::BsdfInfo, mesh, parse, spectrum, texture};
use super::{Loader, MitsubaError, Named, Place};
use crate::scene::{Material, Mesh, Object, Shape};
use glam::{Mat4, Vec2, Vec3};
use roxmltree::Node;
use std::path::Path;

impl Loader<'_> {
    /// Maps a `<shape>`; returns the objects it added (none if dropped).
    pub(super) fn shape<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<Vec<Object>, MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let props = Props::parse(src, &self.params, node)?;
        let id = attr(src, &self.params, node, "id")?;
        let el = ShapeElement::new(src, node, ty, props)?;
        let default_name = format!("{}{}", el.ty, self.objects.len());
        let Some(geometry) = self.shape_geometry(&el)? else {
            return Ok(Vec::new());
        };
        let name = match (&id, &geometry.file) {
            (Some(id), _) => id.clone(),
            (None, Some(file)) => file.clone(),
            (None, None) => default_name,
        };
        self.add_shape_object(&el, id, name, geometry)
    }

    /// The vlf shape of the element's plugin; `None` when it is dropped (approximating).
    fn shape_geometry(&mut self, el: &ShapeElement) -> Result<Option<Geometry>, MitsubaError> {
        let (xf, flip) = (&el.xf, el.flip);
        let shape = match el.ty.as_str() {
            "rectangle" => el.rectangle(),
            "sphere" => self.sphere(el)?,
            "disk" => Shape::Mesh(self.place_mesh(mesh::disk(), xf, flip, true)),
            "cube" => Shape::Mesh(self.place_mesh(mesh::cube(), xf, flip, false)),
            "cylinder" => self.cylinder(el)?,
            "obj" | "ply" => return self.mesh_file(el).map(Some),
            other => {
                self.approximate(
                    &el.place,
                    &el.what,
                    &format!("is a shape plugin '{other}' that vlf does not support"),
                    "nothing (it is dropped)",
                )?;
                return Ok(None);
            }
        };
        Ok(Some(Geometry {
            shape,
            vertex_uvs: Vec::new(),
            file: None,
        }))
    }

    /// A `sphere` (`center`, `radius`); `to_world` must be a similarity and the normals outward.
    fn sphere(&mut self, el: &ShapeElement) -> Result<Shape, MitsubaError> {
        let (src, props, xf) = (el.src, &el.props, &el.xf);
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
                radius_node.unwrap_or(el.node),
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
                &el.xf_place,
                &el.what,
                &format!("has a non-uniform scale or shear in to_world (axis scales {s})"),
                &format!("a sphere of the mean scale {mean}"),
            )?;
        }
        if el.flip {
            self.approximate(
                &el.place,
                &el.what,
                "has flip_normals (an inward-facing sphere)",
                "an outward-facing sphere",
            )?;
        }
        Ok(Shape::Sphere {
            center: xf.point(center),
            radius: radius * mean,
        })
    }

    /// A `cylinder` (`p0`, `p1`, `radius`) as a mesh: the unit cylinder in the frame of its axis.
    fn cylinder(&self, el: &ShapeElement) -> Result<Shape, MitsubaError> {
        let (src, props) = (el.src, &el.props);
        let p0 = props.point(src, "p0")?.map(|p| p.0).unwrap_or(Vec3::ZERO);
        let p1 = props.point(src, "p1")?.map(|p| p.0).unwrap_or(Vec3::Z);
        let (radius, rn) = props
            .float(src, "radius")?
            .map(|(r, n)| (r, Some(n)))
            .unwrap_or((1.0, None));
        let axis = p1 - p0;
        if radius.is_nan() || radius <= 0.0 || axis.length() == 0.0 {
            return Err(src.invalid(
                rn.unwrap_or(el.node),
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
            matrix: el.xf.matrix * local,
            lookat_distance: None,
        };
        Ok(Shape::Mesh(self.place_mesh(
            mesh::cylinder(),
            &full,
            el.flip,
            true,
        )))
    }

    /// An `obj` or `ply` mesh file (`filename`, `face_normals`), placed in the world, its
    /// degenerate triangles handled and its missing normals made smooth.
    fn mesh_file(&mut self, el: &ShapeElement) -> Result<Geometry, MitsubaError> {
        let (src, props) = (el.src, &el.props);
        let (file, file_node) = props.string(src, "filename")?.ok_or_else(|| {
            src.invalid(el.node, format!("{} needs a 'filename' string", el.what))
        })?;
        let path = src.dir.join(&file);
        let mesh_err = |message: String| MitsubaError::Mesh {
            place: src.place(file_node),
            file: path.display().to_string(),
            message,
        };
        let (mut m, uvs) = if el.ty == "obj" {
            mesh::load_obj(&path)
        } else {
            mesh::load_ply(&path)
        }
        .map_err(mesh_err)?;
        let face_normals = props.boolean(src, "face_normals", false)?;
        if face_normals {
            m.normals = None;
        }
        let mut m = self.place_mesh(m, &el.xf, el.flip, false);
        self.drop_degenerate(&mut m, &src.place(file_node), &path)
            .map_err(mesh_err)?;
        if m.normals.is_none() && !face_normals {
            m.compute_smooth_normals();
        }
        Ok(Geometry {
            shape: Shape::Mesh(m),
            vertex_uvs: uvs,
            file: Some(file),
        })
    }

    /// Drops a mesh file's degenerate (zero-area) triangles with a warning when approximating;
    /// otherwise refuses them. `Err` is the message about the mesh file.
    fn drop_degenerate(
        &mut self,
        m: &mut Mesh,
        file_place: &Place,
        path: &Path,
    ) -> Result<(), String> {
        let degenerate: Vec<bool> = (0..m.triangles.len())
            .map(|t| mesh::is_degenerate(m, t))
            .collect();
        let Some(first) = degenerate.iter().position(|&d| d) else {
            return Ok(());
        };
        let count = degenerate.iter().filter(|&&d| d).count();
        if !self.options.approximate {
            return Err(format!(
                "{count} degenerate (zero-area) triangle(s), the first is face {} (--approximate drops them)",
                first + 1
            ));
        }
        self.warnings.push(format!(
            "{file_place}: mesh file '{}': {count} degenerate (zero-area) triangle(s) dropped",
            path.display(),
        ));
        let mut t = 0;
        m.triangles.retain(|_| {
            t += 1;
            !degenerate[t - 1]
        });
        if m.triangles.is_empty() {
            return Err("every triangle is degenerate".into());
        }
        Ok(())
    }

    /// Gives the mapped shape its material and textures, registers its `id` and adds the object.
    fn add_shape_object(
        &mut self,
        el: &ShapeElement,
        id: Option<String>,
        name: String,
        geometry: Geometry,
    ) -> Result<Vec<Object>, MitsubaError> {
        let (src, node, shape) = (el.src, el.node, geometry.shape);
        let material = self.shape_material(src, node, &el.props, &shape, &el.what)?;
        self.warn_unused(src, &el.props);
        let textures = if material.maps.any() {
            let (t, uvs) =
                Self::object_textures(material.maps, &el.ty, &el.xf, &shape, geometry.vertex_uvs);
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
        self.object_places.push(el.place.clone());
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
        for child in &props.children {
            self.shape_child(src, *child, what, &mut bsdf, &mut emission)?;
        }
        for p in &props.props {
            if let parse::Value::Ref(id) = &p.value {
                let _ = props.get(&p.name);
                self.shape_ref(src, p, id, what, &mut bsdf)?;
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

    /// Reads one nested element of a shape: its BSDF (or a `<ref>` to one) into `bsdf`,
    /// its area emitter's radiance into `emission`.
    fn shape_child<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        child: Node<'a, 'i>,
        what: &str,
        bsdf: &mut Option<BsdfInfo>,
        emission: &mut Option<Vec3>,
    ) -> Result<(), MitsubaError> {
        let tag = child.tag_name().name();
        match tag {
            "bsdf" => set_bsdf(bsdf, self.bsdf(src, child)?, src, child, what)?,
            "ref" => {
                let id = required_attr(src, &self.params, child, "id")?;
                set_bsdf(bsdf, self.bsdf_by_id(src, child, &id)?, src, child, what)?
            }
            "emitter" => {
                let radiance = self.area_emitter(src, child)?;
                if emission.replace(radiance).is_some() {
                    return Err(src.invalid(child, format!("{what} has more than one emitter")));
                }
            }
            "medium" | "sensor" => {
                self.approximate(
                    &src.place(child),
                    &format!("<{tag}> inside {what}"),
                    "is not supported by vlf",
                    "nothing (it is dropped)",
                )?;
            }
            other => {
                return Err(src.invalid(child, format!("<{other}> is not allowed inside {what}")))
            }
        }
        Ok(())
    }

    /// The radiance of an `<emitter>` inside a shape, which must be an `area` emitter.
    fn area_emitter<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        child: Node<'a, 'i>,
    ) -> Result<Vec3, MitsubaError> {
        let ty = required_attr(src, &self.params, child, "type")?;
        if ty != "area" {
            return Err(src.invalid(
                child,
                format!("only an 'area' emitter can be attached to a shape, not '{ty}'"),
            ));
        }
        let ep = Props::parse(src, &self.params, child)?;
        let radiance = self.color(src, &ep, "radiance", 1.0, spectrum::Role::Emission)?;
        self.warn_unused(src, &ep);
        Ok(radiance)
    }

    /// Reads a named `<ref name=... id=...>` of a shape: a BSDF into `bsdf`; a medium
    /// is dropped when approximating.
    fn shape_ref(
        &mut self,
        src: &Src,
        p: &parse::Prop,
        id: &str,
        what: &str,
        bsdf: &mut Option<BsdfInfo>,
    ) -> Result<(), MitsubaError> {
        match self.named.get(id) {
            Some(Named::Bsdf(_)) => {
                let b = self.bsdf_by_id(src, p.node, id)?;
                set_bsdf(bsdf, b, src, p.node, what)
            }
            Some(Named::Other(_)) => self.approximate(
                &src.place(p.node),
                &format!("<ref name=\"{}\">", p.name),
                "refers to a medium",
                "nothing (it is dropped)",
            ),
            Some(other) => Err(src.invalid(
                p.node,
                format!("'{id}' is a {}, not usable inside {what}", other.kind()),
            )),
            None => Err(src.invalid(
                p.node,
                format!("no object with id '{id}' is defined before this point"),
            )),
        }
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

/// Sets a shape's BSDF; a second one is an error at `at`.
fn set_bsdf(
    slot: &mut Option<BsdfInfo>,
    b: BsdfInfo,
    src: &Src,
    at: Node,
    what: &str,
) -> Result<(), MitsubaError> {
    if slot.replace(b).is_some() {
        return Err(src.invalid(at, format!("{what} has more than one BSDF")));
    }
    Ok(())
}

/// A `<shape>` element being mapped: its properties and its checked `to_world`.
struct ShapeElement<'s, 'a, 'i> {
    src: &'s Src<'a, 'i>,
    node: Node<'a, 'i>,
    /// The plugin (`type`).
    ty: String,
    /// `<shape type="...">` for messages.
    what: String,
    props: Props<'a, 'i>,
    place: Place,
    /// The affine, invertible `to_world`.
    xf: Xform,
    /// Where `to_world` is written (the shape's place when it is not).
    xf_place: Place,
    /// The determinant of `to_world`'s linear part.
    det: f32,
    flip: bool,
}

impl<'s, 'a, 'i> ShapeElement<'s, 'a, 'i> {
    /// Reads `to_world` (affine and invertible, else an error) and `flip_normals`.
    fn new(
        src: &'s Src<'a, 'i>,
        node: Node<'a, 'i>,
        ty: String,
        props: Props<'a, 'i>,
    ) -> Result<Self, MitsubaError> {
        let place = src.place(node);
        let what = format!("<shape type=\"{ty}\">");
        let (xf, xf_node) = props.transform(src, "to_world")?;
        let xf_place = xf_node
            .map(|n| src.place(n))
            .unwrap_or_else(|| place.clone());
        if !xf.is_affine() {
            return Err(MitsubaError::Invalid {
                place: xf_place,
                message: format!(
                    "to_world of {what} is projective; shapes need an affine transform"
                ),
            });
        }
        let det = xf.linear().determinant();
        if !(det.is_finite() && det.abs() > 1e-12) {
            return Err(MitsubaError::Invalid {
                place: xf_place,
                message: format!("to_world of {what} is singular (determinant {det})"),
            });
        }
        let flip = props.boolean(src, "flip_normals", false)?;
        Ok(ShapeElement {
            src,
            node,
            ty,
            what,
            props,
            place,
            xf,
            xf_place,
            det,
            flip,
        })
    }

    /// A `rectangle` (`[-1,1]^2`, z = 0): its edges swapped under a mirroring `to_world`
    /// (or `flip_normals`) so that the front is `M^-T z`.
    fn rectangle(&self) -> Shape {
        let xf = &self.xf;
        let o = xf.point(Vec3::new(-1.0, -1.0, 0.0));
        let mut u = xf.point(Vec3::new(1.0, -1.0, 0.0)) - o;
        let mut v = xf.point(Vec3::new(-1.0, 1.0, 0.0)) - o;
        if (self.det < 0.0) != self.flip {
            std::mem::swap(&mut u, &mut v);
        }
        Shape::Rectangle {
            origin: o,
            edge_u: u,
            edge_v: v,
        }
    }
}

/// The vlf shape of a `<shape>`, with a mesh file's vertex uvs and file name.
struct Geometry {
    shape: Shape,
    /// Per-vertex uvs of a mesh file (empty otherwise).
    vertex_uvs: Vec<Vec2>,
    /// The `filename` of a mesh file, its object's name when the shape has no `id`.
    file: Option<String>,
}
