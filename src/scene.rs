//! The scene model: shapes, materials and views, validated on construction.
//!
//! This module owns what a scene *is* (geometry in world space, the vlf
//! material, named views). It knows nothing of files (see `mitsuba`) nor of
//! the light field (see `field`).

pub mod coat;
pub mod lights;
pub mod texture;
mod view;

pub use view::{CameraRays, FovAxis, View};

pub use crate::scene::coat::Coat;
use glam::Vec3;
use thiserror::Error;

/// An RGB triple of linear radiance, reflectance or power.
pub type Rgb = Vec3;

/// What went wrong with a scene, naming the object and the fault.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// An object's geometry or material is invalid.
    #[error("object {index} ('{name}'): {problem}")]
    InvalidObject {
        /// Index of the object in the scene.
        index: usize,
        /// The object's name.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// A view is invalid.
    #[error("view {index} ('{name}'): {problem}")]
    InvalidView {
        /// Index of the view in the scene.
        index: usize,
        /// The view's name.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// The scene as a whole is unusable.
    #[error("scene: {0}")]
    Invalid(String),
}

/// The vlf material: diffuse `kd` plus ideal (or glossy) specular `ks`, and emission.
///
/// `kd + ks <= 1` per channel (`ks` weighted by its coat's mean Fresnel
/// reflectance). `glossiness` is the Beckmann/GGX-style roughness `alpha` of
/// the specular lobe: 0 is an ideal mirror. A [`Coat`] makes the specular
/// reflectance `ks * F(cos)` and, under a dielectric, the diffuse radiance
/// seen at `cos` vary as a plastic's do (see [`crate::scene::coat`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Diffuse albedo per channel.
    pub kd: Rgb,
    /// Specular reflectance per channel.
    pub ks: Rgb,
    /// Roughness of the specular lobe (0 = ideal specular).
    pub glossiness: f32,
    /// Emitted radiance (W sr^-1 m^-2) from the front side.
    pub emission: Rgb,
    /// The Fresnel coat of the reflection ([`Coat::None`]: constant).
    pub coat: Coat,
}

impl Default for Material {
    /// Mitsuba's default: diffuse with reflectance 0.5, no emission.
    fn default() -> Self {
        Material {
            kd: Vec3::splat(0.5),
            ks: Vec3::ZERO,
            glossiness: 0.0,
            emission: Vec3::ZERO,
            coat: Coat::None,
        }
    }
}

impl Material {
    /// A purely diffuse material.
    pub fn diffuse(kd: Rgb) -> Self {
        Material {
            kd,
            ..Material::black()
        }
    }

    /// A black, non-emitting material.
    pub fn black() -> Self {
        Material {
            kd: Vec3::ZERO,
            ks: Vec3::ZERO,
            glossiness: 0.0,
            emission: Vec3::ZERO,
            coat: Coat::None,
        }
    }

    /// Whether this material emits light.
    pub fn is_emitter(&self) -> bool {
        self.emission.max_element() > 0.0
    }

    /// Whether this material reflects or transmits anything specularly
    /// (a glass of zero reflectance still refracts).
    pub fn is_specular(&self) -> bool {
        self.ks.max_element() > 0.0 || self.glass().is_some()
    }

    /// The glass interface, where light passes through this material.
    #[inline]
    pub fn glass(&self) -> Option<&crate::scene::coat::Glass> {
        match &self.coat {
            Coat::Glass(g) => Some(g),
            _ => None,
        }
    }

    /// The specular reflectance for light reflected at `cos` from the normal:
    /// `ks` times the coat's Fresnel factor.
    #[inline]
    pub fn specular_at(&self, cos: f32) -> Rgb {
        match self.coat {
            Coat::None => self.ks,
            coat => self.ks * coat.specular(cos),
        }
    }

    /// [`Material::specular_at`] on the side of a surface that `flipped`
    /// says (a two-sided object's flipped copy faces its inside): glass
    /// reflects as the side the light is on meets it.
    #[inline]
    pub fn specular_on(&self, cos: f32, flipped: bool) -> Rgb {
        match self.glass() {
            Some(glass) => self.ks * glass.reflectance(cos, flipped),
            None => self.specular_at(cos),
        }
    }

    /// The factor on the view-independent diffuse radiance leaving at `cos`
    /// from the normal (1 unless a dielectric coat covers the base).
    #[inline]
    pub fn diffuse_out(&self, cos: f32) -> f32 {
        self.coat.diffuse_out(cos)
    }

    /// Whether the specular lobe is glossy rather than ideal.
    pub fn is_glossy(&self) -> bool {
        self.is_specular() && self.glossiness > 0.0
    }

    /// Checks the physical constraints; returns what is wrong, if anything.
    pub fn check(&self) -> Result<(), String> {
        for (label, v) in [
            ("kd", self.kd),
            ("ks", self.ks),
            ("emission", self.emission),
        ] {
            if !v.is_finite() {
                return Err(format!("{label} {v} is not finite"));
            }
            if v.min_element() < 0.0 {
                return Err(format!("{label} {v} is negative"));
            }
        }
        self.coat.check()?;
        let sum = match self.coat {
            Coat::None => self.kd + self.ks,
            coat => self.kd + self.ks * coat.mean_specular(),
        };
        if sum.max_element() > 1.0 + 1e-5 {
            return Err(format!(
                "kd + ks = {sum} exceeds 1 in some channel (kd {}, ks {})",
                self.kd, self.ks
            ));
        }
        if !self.glossiness.is_finite() || self.glossiness < 0.0 || self.glossiness > 1.0 {
            return Err(format!("glossiness {} is outside [0, 1]", self.glossiness));
        }
        Ok(())
    }
}

/// A triangle mesh in world space.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (same length as `positions`), if any.
    pub normals: Option<Vec<Vec3>>,
    /// Triangles as indices into `positions`; winding gives the front face.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// The three corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Fills `normals` with smooth vertex normals as Mitsuba computes them
    /// for a mesh file without normals: each face's unit normal weighted by
    /// its angle at the vertex (Thuermer and Wuethrich), so that how a face
    /// is split into triangles does not tilt the normal.
    pub fn compute_smooth_normals(&mut self) {
        let mut normals = vec![Vec3::ZERO; self.positions.len()];
        for t in 0..self.triangles.len() {
            let corners = self.corners(t);
            let n = (corners[1] - corners[0])
                .cross(corners[2] - corners[0])
                .normalize_or_zero();
            for (i, &v) in self.triangles[t].iter().enumerate() {
                let p = corners[i];
                let to_next = (corners[(i + 1) % 3] - p).normalize_or_zero();
                let to_previous = (corners[(i + 2) % 3] - p).normalize_or_zero();
                let angle = to_next.dot(to_previous).clamp(-1.0, 1.0).acos();
                normals[v as usize] += n * angle;
            }
        }
        for n in &mut normals {
            *n = n.normalize_or_zero();
        }
        self.normals = Some(normals);
    }
}

/// The geometry of one object.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A sphere; its outward side is the front.
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius (> 0).
        radius: f32,
    },
    /// A planar parallelogram `origin + s*edge_u + t*edge_v`, s, t in [0, 1].
    /// The front faces `edge_u x edge_v`.
    Rectangle {
        /// One corner.
        origin: Vec3,
        /// First edge from `origin`.
        edge_u: Vec3,
        /// Second edge from `origin`.
        edge_v: Vec3,
    },
    /// A triangle mesh.
    Mesh(Mesh),
}

impl Shape {
    /// Axis-aligned bounding box `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Shape::Sphere { center, radius } => (*center - *radius, *center + *radius),
            Shape::Rectangle {
                origin,
                edge_u,
                edge_v,
            } => {
                let pts = [
                    *origin,
                    *origin + *edge_u,
                    *origin + *edge_v,
                    *origin + *edge_u + *edge_v,
                ];
                bounds_of(&pts)
            }
            Shape::Mesh(mesh) => bounds_of(&mesh.positions),
        }
    }

    /// Surface area.
    pub fn area(&self) -> f32 {
        match self {
            Shape::Sphere { radius, .. } => 4.0 * std::f32::consts::PI * radius * radius,
            Shape::Rectangle { edge_u, edge_v, .. } => edge_u.cross(*edge_v).length(),
            Shape::Mesh(mesh) => (0..mesh.triangles.len())
                .map(|t| {
                    let [a, b, c] = mesh.corners(t);
                    0.5 * (b - a).cross(c - a).length()
                })
                .sum(),
        }
    }

    fn check(&self) -> Result<(), String> {
        match self {
            Shape::Sphere { center, radius } => {
                if !center.is_finite() {
                    return Err(format!("sphere centre {center} is not finite"));
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(format!(
                        "sphere radius {radius} must be positive and finite"
                    ));
                }
            }
            Shape::Rectangle {
                origin,
                edge_u,
                edge_v,
            } => {
                if !(origin.is_finite() && edge_u.is_finite() && edge_v.is_finite()) {
                    return Err("rectangle has non-finite coordinates".into());
                }
                let area = edge_u.cross(*edge_v).length();
                if area <= 1e-12 * (edge_u.length_squared() + edge_v.length_squared()).max(1e-30)
                    || area == 0.0
                {
                    return Err("rectangle is degenerate (zero area)".into());
                }
            }
            Shape::Mesh(mesh) => {
                if mesh.triangles.is_empty() {
                    return Err("mesh has no triangles".into());
                }
                if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
                    return Err(format!("mesh vertex {i} is not finite"));
                }
                if let Some(normals) = &mesh.normals {
                    if normals.len() != mesh.positions.len() {
                        return Err("mesh has a different number of normals and vertices".into());
                    }
                }
                let count = mesh.positions.len() as u32;
                for (t, tri) in mesh.triangles.iter().enumerate() {
                    if let Some(&bad) = tri.iter().find(|&&v| v >= count) {
                        return Err(format!(
                            "triangle {t} refers to vertex {bad}, but the mesh has {count} vertices"
                        ));
                    }
                    let [a, b, c] = mesh.corners(t);
                    let n = (b - a).cross(c - a);
                    let scale = (b - a).length_squared().max((c - a).length_squared());
                    if n.length_squared() <= 1e-14 * scale * scale || scale == 0.0 {
                        return Err(format!("triangle {t} is degenerate (zero area)"));
                    }
                }
            }
        }
        Ok(())
    }
}

fn bounds_of(points: &[Vec3]) -> (Vec3, Vec3) {
    points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// One object: a shape with a material.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// A name for messages (the Mitsuba `id`, or a generated one).
    pub name: String,
    /// Geometry in world space.
    pub shape: Shape,
    /// Surface material.
    pub material: Material,
    /// Whether both sides reflect (and emit) light; otherwise only the front.
    pub two_sided: bool,
}

/// A validated scene: objects and views.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The objects, in file order.
    pub objects: Vec<Object>,
    /// The views, in file order (the first is the default).
    pub views: Vec<View>,
    /// The textures and which objects read them (empty for none).
    pub textures: crate::scene::texture::SceneTextures,
    /// The lights that are no surface: point, spot and directional lights
    /// and the environment (empty for none).
    pub lights: crate::scene::lights::Lights,
}

impl Scene {
    /// The material of object `object` with its textures read at point `p`
    /// of its triangle `triangle` (any for a shape that is no mesh): what a
    /// path tracer over the scene reads at a hit.
    pub fn material_at(&self, object: u32, triangle: u32, p: Vec3) -> Material {
        let o = &self.objects[object as usize];
        let textures = &self.textures;
        let Some(Some(t)) = textures.objects.get(object as usize) else {
            return o.material;
        };
        let uv = t.uv.analytic(p).unwrap_or_else(|| match &o.shape {
            Shape::Mesh(mesh) => {
                let uvs = &textures.vertex_uvs[object as usize];
                let corners = mesh.corners(triangle as usize);
                crate::scene::texture::triangle_uv(
                    corners,
                    crate::scene::texture::corner_uvs(uvs, mesh.triangles[triangle as usize]),
                    p,
                )
            }
            _ => glam::Vec2::ZERO,
        });
        let (kd, ks) = t.read(&textures.textures, (o.material.kd, o.material.ks), uv);
        Material {
            kd,
            ks,
            ..o.material
        }
    }

    /// Builds a scene and checks every object and view.
    pub fn new(objects: Vec<Object>, views: Vec<View>) -> Result<Self, SceneError> {
        let scene = Scene {
            objects,
            views,
            textures: Default::default(),
            lights: Default::default(),
        };
        scene.validate()?;
        Ok(scene)
    }

    /// The scene with `textures` on its objects, checked.
    pub fn with_textures(
        mut self,
        textures: crate::scene::texture::SceneTextures,
    ) -> Result<Self, SceneError> {
        textures
            .check(self.objects.len())
            .map_err(SceneError::Invalid)?;
        for (index, (object, uvs)) in self.objects.iter().zip(&textures.vertex_uvs).enumerate() {
            let vertices = match &object.shape {
                Shape::Mesh(mesh) => mesh.positions.len(),
                _ => 0,
            };
            if !uvs.is_empty() && uvs.len() != vertices {
                return Err(SceneError::InvalidObject {
                    index,
                    name: object.name.clone(),
                    problem: format!("{} vertex uvs for {vertices} vertices", uvs.len()),
                });
            }
        }
        self.textures = textures;
        Ok(self)
    }

    /// The scene lit also by `lights`, checked.
    pub fn with_lights(mut self, lights: crate::scene::lights::Lights) -> Result<Self, SceneError> {
        lights.check().map_err(SceneError::Invalid)?;
        self.lights = lights;
        Ok(self)
    }

    /// Checks every object and view, naming the first that is invalid.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.objects.is_empty() {
            return Err(SceneError::Invalid("the scene has no objects".into()));
        }
        for (index, object) in self.objects.iter().enumerate() {
            let fail = |problem: String| SceneError::InvalidObject {
                index,
                name: object.name.clone(),
                problem,
            };
            object.shape.check().map_err(fail)?;
            object.material.check().map_err(fail)?;
        }
        for (index, view) in self.views.iter().enumerate() {
            view.check().map_err(|problem| SceneError::InvalidView {
                index,
                name: view.name.clone(),
                problem,
            })?;
        }
        Ok(())
    }

    /// Axis-aligned bounding box of all objects.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.objects.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), o| {
                let (a, b) = o.shape.bounds();
                (lo.min(a), hi.max(b))
            },
        )
    }

    /// The bounding sphere `(centre, radius)` around the bounding box.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let (lo, hi) = self.bounds();
        let center = 0.5 * (lo + hi);
        let radius = (0.5 * (hi - lo).length()).max(1e-6);
        (center, radius * 1.001)
    }

    /// Total number of primitives (spheres, rectangles and triangles).
    pub fn primitive_count(&self) -> usize {
        self.objects
            .iter()
            .map(|o| match &o.shape {
                Shape::Mesh(m) => m.triangles.len(),
                _ => 1,
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube of 8 shared vertices, each face split along one diagonal:
    /// Mitsuba's angle weighting gives every corner the diagonal of the
    /// cube as its normal however the faces are split (weighting by area
    /// would lean each corner towards the faces split at it).
    #[test]
    fn smooth_normals_weight_faces_by_angle() {
        let positions: Vec<Vec3> = (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 != 0 { 1.0 } else { -1.0 },
                    if i & 2 != 0 { 1.0 } else { -1.0 },
                    if i & 4 != 0 { 1.0 } else { -1.0 },
                )
            })
            .collect();
        let faces = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut mesh = Mesh {
            positions: positions.clone(),
            normals: None,
            triangles: faces
                .iter()
                .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
                .collect(),
        };
        mesh.compute_smooth_normals();
        let normals = mesh.normals.expect("computed");
        for (p, n) in positions.iter().zip(&normals) {
            let expected = p.normalize();
            assert!(
                (*n - expected).length() < 1e-5,
                "corner {p}: normal {n}, expected {expected}"
            );
        }
    }

    fn sphere(radius: f32) -> Object {
        Object {
            name: "ball".into(),
            shape: Shape::Sphere {
                center: Vec3::ZERO,
                radius,
            },
            material: Material::default(),
            two_sided: false,
        }
    }

    #[test]
    fn rejects_bad_radius_with_name() {
        for r in [0.0, -1.0, f32::NAN] {
            let err = Scene::new(vec![sphere(r)], vec![]).unwrap_err();
            let text = err.to_string();
            assert!(text.contains("ball") && text.contains("radius"), "{text}");
        }
    }

    #[test]
    fn rejects_energy_gain() {
        let mut o = sphere(1.0);
        o.material.kd = Vec3::splat(0.6);
        o.material.ks = Vec3::new(0.3, 0.5, 0.1);
        let text = Scene::new(vec![o], vec![]).unwrap_err().to_string();
        assert!(text.contains("kd + ks"), "{text}");
    }

    #[test]
    fn rejects_degenerate_triangle() {
        let mesh = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            normals: None,
            triangles: vec![[0, 1, 2]],
        };
        let o = Object {
            name: "m".into(),
            shape: Shape::Mesh(mesh),
            material: Material::default(),
            two_sided: false,
        };
        let text = Scene::new(vec![o], vec![]).unwrap_err().to_string();
        assert!(text.contains("degenerate"), "{text}");
    }

    #[test]
    fn centre_pixel_looks_forward() {
        let v = View::look_at(
            "v",
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::ZERO,
            Vec3::Y,
            40.0,
            300,
            200,
        );
        let d = v.direction_through(150.0, 100.0);
        assert!((d - Vec3::NEG_Z).length() < 1e-6);
        // Right edge at half the horizontal field of view; image x grows to the right.
        let r = v.direction_through(300.0, 100.0);
        assert!(r.x > 0.0);
        assert!((r.x.atan2(-r.z).to_degrees() - 20.0).abs() < 1e-3);
        // Top row looks up.
        assert!(v.direction_through(150.0, 0.0).y > 0.0);
    }
}
