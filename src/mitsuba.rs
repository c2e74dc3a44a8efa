//! Mitsuba 3 XML scenes in, a validated vlf [`Scene`] out.
//!
//! This module owns reading scene files: XML parsing (with `$name`
//! parameters from `<default>` and [`LoadOptions::defines`], `<include>`,
//! `id`/`ref`), transforms, spectra (in sRGB as Mitsuba's RGB variants make them), mesh
//! files (OBJ, PLY), the mapping of Mitsuba plugins onto the vlf scene model,
//! and error messages that point at `FILE:LINE:COL`. It must not decide what
//! a valid scene is: that is [`Scene::new`], whose complaints are mapped back
//! to the element of the offending shape or sensor.
//!
//! # What is read, and how it maps
//!
//! | Mitsuba | vlf |
//! |---|---|
//! | `shape` `rectangle` (`[-1,1]^2`, z = 0, normal +z) | [`Shape::Rectangle`](crate::scene::Shape::Rectangle); edges swapped under a mirroring `to_world` so the front is `M^-T z` |
//! | `shape` `sphere` (`center`, `radius`) | [`Shape::Sphere`](crate::scene::Shape::Sphere); `to_world` must be a similarity (non-uniform scale: refused, or averaged when approximating) |
//! | `shape` `obj`, `ply` (`filename`, `face_normals`, `flip_normals`) | [`Shape::Mesh`](crate::scene::Shape::Mesh); normals by `M^-T`; files without normals get smooth normals unless `face_normals` |
//! | `shape` `cube`, `disk`, `cylinder` | [`Shape::Mesh`](crate::scene::Shape::Mesh) (disk and cylinder with 128 segments) |
//! | `bsdf` `diffuse` (`reflectance` = 0.5) | `kd = reflectance` |
//! | `bsdf` `conductor` (`material="none"`, `specular_reflectance` = 1) | `ks = specular_reflectance`, `glossiness = 0` |
//! | `bsdf` `conductor` with a named `material` or `eta`/`k` | as above, with a [`Coat::Conductor`](crate::scene::coat::Coat) (Mitsuba's metals in RGB): `ks * F_conductor(cos)` |
//! | `bsdf` `roughconductor` (as above, `alpha` = 0.1) | `ks` and coat as above, `glossiness = alpha` (`alpha_u`/`alpha_v` averaged, with a warning, when they differ) |
//! | `bsdf` `plastic`, `roughplastic` (`int_ior`, `ext_ior`, numbers or Mitsuba's names) | `kd = (1 - Fdr_ext) diffuse_reflectance`, `ks = specular_reflectance`, a [`Coat::Dielectric`](crate::scene::coat::Coat); rough: `glossiness = alpha` |
//! | `bsdf` `dielectric`, `thindielectric` (`int_ior`, `ext_ior`, `specular_reflectance`, `specular_transmittance`) | two-sided, `ks = specular_reflectance`, a [`Coat::Glass`](crate::scene::coat::Coat) of index `int_ior / ext_ior`: `ks * F` reflected, `kt * (1 - F)` refracted (a thin pane: passed straight through) |
//! | `bsdf` `mask` of constant `opacity` 1 | the nested BSDF |
//! | `bsdf` `principled` | reduced, with a warning, to a coated diffuse (no metal) or a diffuse plus specular (metal), `glossiness = roughness^2` |
//! | `bsdf` `blendbsdf` (`weight` w = 0.5) | `kd`, `ks` = `(1-w)*first + w*second`; glossiness from the specular part |
//! | `bsdf` `twosided` | the nested BSDF with [`Object::two_sided`] set |
//! | no `bsdf` | diffuse 0.5 |
//! | `emitter` `area` inside a shape (`radiance` = 1) | `emission = radiance` |
//! | `emitter` `point`, `spot`, `directional`, `constant`, `envmap` | [`crate::scene::lights::Lights`] of the scene (see `emitter.rs`) |
//! | `sensor` `perspective`, `thinlens` (`fov`, `fov_axis`, `focal_length`, `to_world`, `aperture_radius`, `focus_distance`) | [`View`] named by its `id`, else `view0`, `view1`, ... |
//! | `film` `hdrfilm` (`width` = 768, `height` = 576) | [`View::width`], [`View::height`] |
//! | `integrator` `path`, `volpath`, `prb`, ... (`max_depth`), `direct` | [`LoadedScene::max_depth`] (`direct`: 2) |
//! | spectra (`<spectrum>` values, files, `regular`, `irregular`, `blackbody`, `uniform`, `rawconstant`, `srgb`, `d65`) | linear sRGB as Mitsuba's RGB variants make it (see `spectrum.rs`) |
//! | `rfilter` | checked; vlf's pixels weigh their samples equally (`box`); other filters with a warning |
//! | `sampler`, `near_clip`, `far_clip` | ignored |
//!
//! Anything the vlf model cannot represent is refused with an
//! [`MitsubaError::Unsupported`] naming the element and its place, unless
//! [`LoadOptions::approximate`] is set; then it is replaced by the nearest vlf
//! equivalent and a warning says so:
//!
//! | refused by default | approximation |
//! |---|---|
//! | textures (`<texture>`, texture `ref`s) | their mean (bitmaps: the image mean, checkerboard: the mean colour, otherwise 0.5 grey) |
//! | `roughdielectric` | smooth glass of its index (`dielectric`) |
//! | `mask` of opacity `a` < 1 | the nested BSDF scaled by `a` (a textured opacity: the nested BSDF) |
//! | `bumpmap`, `normalmap` | the nested BSDF |
//! | other BSDF plugins | diffuse 0.5 |
//! | other emitters (`projector`, `sunsky`, ...), other sensors, `shapegroup`, `instance`, `serialized`, media | dropped |
//! | an emitting two-sided rectangle or mesh (Mitsuba emits from the front only) | emits from both sides |
//! | a camera `to_world` with scale, shear or mirroring | its orthonormalised rotation |
//! | degenerate triangles in a mesh file | dropped |
//! | `max_depth` 0, integrators of other quantities (`aov`, `depth`, ...) | depth 1; radiance without a depth limit |
//!
//! `docs/scenes.md` has the whole of Mitsuba 3's plugin list against this.
//!
//! Meshes keep their winding under a mirroring `to_world`, as in Mitsuba
//! (the geometric normal follows the transformed winding); the analytic
//! shapes (`rectangle`, `disk`, `cylinder`) keep their frame's normal `M^-T n`.

mod bsdf;
mod cie;
mod emitter;
mod mesh;
mod parse;
mod sensor;
mod shape;
mod spectrum;
mod texture;

use crate::scene::{Object, Scene, SceneError, View};
use bsdf::BsdfInfo;
pub use mesh::{read_obj, read_ply};
use parse::{attr, required_attr, Params, Props, Src};
use roxmltree::Node;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// The built-in demo scene: the repository's copy of `paper_a_front.xml`.
pub const DEMO_XML: &str = include_str!("../scenes/paper_a_front.xml");

/// How strictly to map Mitsuba onto the vlf model, and the scene's parameters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Replace what vlf cannot represent by the nearest equivalent (with a
    /// warning) instead of refusing the scene.
    pub approximate: bool,
    /// `$name` parameters set as `mitsuba -D name=value` sets them: they
    /// override the scene's `<default>`s and need none; as in Mitsuba, one
    /// that no `$name` in the scene uses is an error. The last of a name wins.
    pub defines: Vec<(String, String)>,
}

/// Parses a `-D NAME=VALUE` argument (split at the first `=`; the name is
/// letters, digits and `_`, as a `$name` in a scene can only be).
pub fn parse_define(arg: &str) -> Result<(String, String), String> {
    let Some((name, value)) = arg.split_once('=') else {
        return Err(format!("expected NAME=VALUE, got '{arg}'"));
    };
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!(
            "'{name}' in '{arg}' is not a parameter name (letters, digits and '_', as in $name)"
        ));
    }
    Ok((name.to_string(), value.to_string()))
}

/// A loaded scene and the warnings raised while mapping it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedScene {
    /// The validated scene.
    pub scene: Scene,
    /// One line per approximation or ignored property, each starting with `FILE:LINE:COL:`.
    pub warnings: Vec<String>,
    /// The integrator's bounce limit: Mitsuba's `max_depth` (1: emitters
    /// only, 2: direct light, 3: one indirect bounce, ...); `None` for no
    /// limit (`-1`, the default, or no integrator).
    pub max_depth: Option<u32>,
    /// The integrator's `hide_emitters`: the emitters (and the environment)
    /// seen straight from the eye are black; they still light the scene and
    /// show in reflections.
    pub hide_emitters: bool,
}

/// A position in a scene file (1-based line and column).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Place {
    /// The file (as given, or the include path).
    pub file: String,
    /// Line, from 1.
    pub line: u32,
    /// Column, from 1.
    pub column: u32,
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// Why a Mitsuba scene could not be loaded; every variant with a place prints `FILE:LINE:COL: ...`.
#[derive(Debug, thiserror::Error)]
pub enum MitsubaError {
    /// The scene file itself could not be read.
    #[error("{path}: cannot read scene file: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The XML is not well formed.
    #[error("{place}: malformed XML: {message}")]
    Xml {
        /// Where the parser stopped.
        place: Place,
        /// The parser's message.
        message: String,
    },
    /// A missing, unknown, mistyped or out-of-range element, attribute or value.
    #[error("{place}: {message}")]
    Invalid {
        /// The offending element.
        place: Place,
        /// What is wrong.
        message: String,
    },
    /// A feature the vlf model cannot represent (see [`LoadOptions::approximate`]).
    #[error("{place}: {element} {message}; vlf cannot represent this (--approximate would use {substitute})")]
    Unsupported {
        /// The element.
        place: Place,
        /// The element as written, e.g. `<bsdf type="plastic">`.
        element: String,
        /// What vlf cannot represent.
        message: String,
        /// What approximating would put in its place.
        substitute: String,
    },
    /// A mesh file is missing, unreadable or invalid.
    #[error("{place}: mesh file '{file}': {message}")]
    Mesh {
        /// The shape element that refers to the file.
        place: Place,
        /// The mesh file.
        file: String,
        /// What is wrong with it.
        message: String,
    },
    /// A texture's image file is missing, unreadable or invalid.
    #[error("{place}: texture file '{file}': {message} (--approximate uses 0.5 grey)")]
    Texture {
        /// The `<texture>` element that refers to the file.
        place: Place,
        /// The image file.
        file: String,
        /// What is wrong with it.
        message: String,
    },
    /// A `-D` parameter that no `$name` in the scene uses (Mitsuba refuses these too).
    #[error("{file}: -D {name}={value} is not used: the scene has no '${name}' (Mitsuba refuses unused parameters too)")]
    UnusedDefine {
        /// The scene file.
        file: String,
        /// The parameter's name.
        name: String,
        /// Its value.
        value: String,
    },
    /// The mapped scene failed validation ([`Scene::new`]).
    #[error("{place}: {source}")]
    Scene {
        /// The shape or sensor element of the offending object or view.
        place: Place,
        /// The validation error.
        source: SceneError,
    },
}

/// Loads a Mitsuba 3 XML scene file; relative paths inside resolve against its folder.
pub fn load_file(path: &Path, options: &LoadOptions) -> Result<LoadedScene, MitsubaError> {
    let xml = std::fs::read_to_string(path).map_err(|source| MitsubaError::Read {
        path: path.display().to_string(),
        source,
    })?;
    let base = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut loader = Loader::new(options);
    if let Ok(c) = path.canonicalize() {
        loader.include_stack.push(c);
    }
    loader.run(&xml, &path.display().to_string(), &base)
}

/// Loads a Mitsuba 3 XML scene from a string; `source_name` names it in messages and
/// `base_dir` resolves relative mesh and include paths.
pub fn load_str(
    xml: &str,
    source_name: &str,
    base_dir: &Path,
    options: &LoadOptions,
) -> Result<LoadedScene, MitsubaError> {
    Loader::new(options).run(xml, source_name, base_dir)
}

/// The built-in demo scene ([`DEMO_XML`], the Cornell-style box of the paper).
pub fn demo_scene() -> Scene {
    load_str(
        DEMO_XML,
        "scenes/paper_a_front.xml",
        Path::new("."),
        &LoadOptions::default(),
    )
    .expect("the built-in demo scene (scenes/paper_a_front.xml) is valid; a test checks it")
    .scene
}

/// Something registered under an `id`.
#[derive(Debug, Clone)]
enum Named {
    Bsdf(BsdfInfo),
    /// Indices of the objects a shape added.
    Shape(Vec<usize>),
    Texture(texture::Found),
    Spectrum(bsdf::SpectrumPlugin),
    Other(String),
}

impl Named {
    fn kind(&self) -> String {
        match self {
            Named::Bsdf(_) => "BSDF".into(),
            Named::Shape(_) => "shape".into(),
            Named::Texture(_) => "texture".into(),
            Named::Spectrum(_) => "spectrum".into(),
            Named::Other(tag) => tag.clone(),
        }
    }
}

/// The state of one load: everything mapped so far.
struct Loader<'o> {
    options: &'o LoadOptions,
    params: Params,
    warnings: Vec<String>,
    named: HashMap<String, Named>,
    defined_at: HashMap<String, Place>,
    objects: Vec<Object>,
    object_places: Vec<Place>,
    /// The textures read so far.
    textures: Vec<crate::scene::texture::Texture>,
    /// Per object: its textured channels, and a mesh's vertex uvs.
    object_textures: Vec<(
        Option<crate::scene::texture::ObjectTextures>,
        Vec<glam::Vec2>,
    )>,
    views: Vec<View>,
    view_places: Vec<Place>,
    include_stack: Vec<PathBuf>,
    /// The `<integrator>` met so far and its bounce limit.
    integrator: Option<(Place, Option<u32>)>,
    /// The lights that are no surface, read so far.
    lights: crate::scene::lights::Lights,
    /// Where the environment emitter was read, if one was.
    environment_at: Option<Place>,
    /// The integrator's `hide_emitters`.
    hide_emitters: bool,
}

const MAX_INCLUDE_DEPTH: usize = 32;

impl<'o> Loader<'o> {
    fn new(options: &'o LoadOptions) -> Self {
        Loader {
            options,
            params: Params::new(options.defines.iter().cloned().collect()),
            warnings: Vec::new(),
            named: HashMap::new(),
            defined_at: HashMap::new(),
            objects: Vec::new(),
            object_places: Vec::new(),
            textures: Vec::new(),
            object_textures: Vec::new(),
            views: Vec::new(),
            view_places: Vec::new(),
            include_stack: Vec::new(),
            integrator: None,
            lights: Default::default(),
            environment_at: None,
            hide_emitters: false,
        }
    }

    fn run(mut self, xml: &str, file: &str, dir: &Path) -> Result<LoadedScene, MitsubaError> {
        let doc = parse_xml(xml, file)?;
        let root = doc.root_element();
        let src = Src {
            doc: &doc,
            file,
            dir,
            legacy: false,
        };
        self.document(&src, root)?;
        if let Some((name, value)) = self
            .options
            .defines
            .iter()
            .find(|(name, _)| !self.params.was_used(name))
        {
            return Err(MitsubaError::UnusedDefine {
                file: file.to_string(),
                name: name.clone(),
                value: value.clone(),
            });
        }
        let objects = std::mem::take(&mut self.objects);
        let views = std::mem::take(&mut self.views);
        let textured = self.object_textures.iter().any(|(t, _)| t.is_some());
        let (maps, vertex_uvs) = std::mem::take(&mut self.object_textures)
            .into_iter()
            .unzip();
        let mut textures = crate::scene::texture::SceneTextures {
            textures: std::mem::take(&mut self.textures),
            objects: maps,
            vertex_uvs,
        };
        textures.drop_unread();
        let lights = std::mem::take(&mut self.lights);
        let scene = Scene::new(objects, views)
            .and_then(|scene| {
                if textured {
                    scene.with_textures(textures)
                } else {
                    Ok(scene)
                }
            })
            .and_then(|scene| scene.with_lights(lights));
        let scene = scene.map_err(|source| {
            let place = match &source {
                SceneError::InvalidObject { index, .. } => self.object_places.get(*index).cloned(),
                SceneError::InvalidView { index, .. } => self.view_places.get(*index).cloned(),
                SceneError::Invalid(_) => None,
            };
            MitsubaError::Scene {
                place: place.unwrap_or_else(|| src.place(root)),
                source,
            }
        })?;
        Ok(LoadedScene {
            scene,
            warnings: self.warnings,
            max_depth: self.integrator.and_then(|(_, d)| d),
            hide_emitters: self.hide_emitters,
        })
    }

    /// Refuses (default) or accepts with a warning something vlf cannot represent.
    fn approximate(
        &mut self,
        place: &Place,
        element: &str,
        problem: &str,
        substitute: &str,
    ) -> Result<(), MitsubaError> {
        if self.options.approximate {
            self.warnings.push(format!(
                "{place}: {element} {problem}; approximated by {substitute}"
            ));
            Ok(())
        } else {
            Err(MitsubaError::Unsupported {
                place: place.clone(),
                element: element.to_string(),
                message: problem.to_string(),
                substitute: substitute.to_string(),
            })
        }
    }

    /// Registers `id`; ids must be unique.
    fn define(
        &mut self,
        src: &Src,
        node: Node,
        id: String,
        what: Named,
    ) -> Result<(), MitsubaError> {
        if let Some(first) = self.defined_at.get(&id) {
            return Err(src.invalid(node, format!("id '{id}' is already used at {first}")));
        }
        self.defined_at.insert(id.clone(), src.place(node));
        self.named.insert(id, what);
        Ok(())
    }

    fn warn_unused(&mut self, src: &Src, props: &Props) {
        for p in props.unused() {
            self.warnings.push(format!(
                "{}: property '{}' of {} is not used by vlf; ignored",
                src.place(p.node),
                p.name,
                props.what
            ));
        }
    }

    /// Processes a `<scene>` element (the top file or an included one).
    fn document<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        root: Node<'a, 'i>,
    ) -> Result<(), MitsubaError> {
        if root.tag_name().name() != "scene" {
            return Err(src.invalid(
                root,
                format!(
                    "the root element must be <scene>, not <{}>",
                    root.tag_name().name()
                ),
            ));
        }
        let legacy = match root.attribute("version") {
            Some(v) => {
                v.split('.')
                    .next()
                    .and_then(|m| m.trim().parse::<u32>().ok())
                    .unwrap_or(3)
                    < 2
            }
            None => false,
        };
        let src = Src { legacy, ..*src };
        // Defaults first, so that `$name` works anywhere in the file; the first definition wins.
        for d in root.children().filter(|n| n.has_tag_name("default")) {
            let name = required_attr(&src, &self.params, d, "name")?;
            let value = required_attr(&src, &self.params, d, "value")?;
            self.params.values.entry(name).or_insert(value);
        }
        for node in root.descendants() {
            for a in node.attributes() {
                self.params.mark_mentions(a.value());
            }
        }
        for child in root.children().filter(|n| n.is_element()) {
            self.scene_child(&src, child)?;
        }
        Ok(())
    }

    /// Processes one element of a `<scene>`.
    fn scene_child<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(), MitsubaError> {
        let tag = node.tag_name().name();
        match tag {
            "default" | "sampler" => {}
            "integrator" => self.integrator(src, node)?,
            "include" => self.include(src, node)?,
            "shape" => {
                self.shape(src, node)?;
            }
            "sensor" => self.sensor(src, node)?,
            "bsdf" => {
                let id = attr(src, &self.params, node, "id")?;
                self.bsdf(src, node)?;
                if id.is_none() {
                    self.warn_no_id(src, node, tag);
                }
            }
            "texture" | "spectrum" if bsdf::is_spectrum_plugin(src, &self.params, node)? => {
                let plugin = self.spectrum_plugin(src, node)?;
                match attr(src, &self.params, node, "id")? {
                    Some(id) => self.define(src, node, id, Named::Spectrum(plugin))?,
                    None => self.warn_no_id(src, node, tag),
                }
            }
            "texture" => {
                let found = self.texture(src, node)?;
                if let Some(id) = attr(src, &self.params, node, "id")? {
                    self.define(src, node, id, Named::Texture(found))?;
                }
            }
            "emitter" => {
                let ty = required_attr(src, &self.params, node, "type")?;
                if ty == "area" {
                    return Err(
                        src.invalid(node, "an area emitter must be placed inside a <shape>")
                    );
                }
                self.emitter(src, node, &ty)?;
            }
            "medium" | "phase" | "volume" => self.medium(src, node, tag)?,
            "ref" => self.scene_ref(src, node)?,
            other => {
                return Err(src.invalid(
                    node,
                    format!("unknown or misplaced element <{other}> inside <scene>"),
                ));
            }
        }
        Ok(())
    }

    /// Warns that a top-level `<tag>` without an `id` cannot be used.
    fn warn_no_id(&mut self, src: &Src, node: Node, tag: &str) {
        self.warnings.push(format!(
            "{}: a top-level <{tag}> without an 'id' cannot be used; ignored",
            src.place(node)
        ));
    }

    /// A `<medium>`, `<phase>` or `<volume>` (participating media): refused, or dropped
    /// when approximating (its `id` still registered).
    fn medium(&mut self, src: &Src, node: Node, tag: &str) -> Result<(), MitsubaError> {
        let ty = attr(src, &self.params, node, "type")?.unwrap_or_default();
        self.approximate(
            &src.place(node),
            &format!("<{tag} type=\"{ty}\">"),
            "describes participating media, which vlf does not have",
            "nothing (it is dropped)",
        )?;
        if let Some(id) = attr(src, &self.params, node, "id")? {
            self.define(src, node, id, Named::Other(tag.to_string()))?;
        }
        Ok(())
    }

    /// A top-level `<ref id=...>`: a shape's objects are added again; other objects are ignored.
    fn scene_ref(&mut self, src: &Src, node: Node) -> Result<(), MitsubaError> {
        let id = required_attr(src, &self.params, node, "id")?;
        match self.named.get(&id) {
            Some(Named::Shape(indices)) => {
                for i in indices.clone() {
                    self.objects.push(self.objects[i].clone());
                    self.object_textures.push(self.object_textures[i].clone());
                    self.object_places.push(src.place(node));
                }
            }
            Some(_) => {}
            None => {
                return Err(src.invalid(
                    node,
                    format!("no object with id '{id}' is defined before this point"),
                ))
            }
        }
        Ok(())
    }

    /// Reads an `<integrator>`: the path tracers' `max_depth` becomes the
    /// build's bounce limit; `direct` is a limit of 2.
    fn integrator<'a, 'i>(
        &mut self,
        src: &Src<'a, 'i>,
        node: Node<'a, 'i>,
    ) -> Result<(), MitsubaError> {
        let ty = required_attr(src, &self.params, node, "type")?;
        let place = src.place(node);
        if let Some((first, _)) = &self.integrator {
            return Err(src.invalid(
                node,
                format!("a scene has one <integrator>; the first is at {first}"),
            ));
        }
        let props = Props::parse(src, &self.params, node)?;
        let what = props.what.clone();
        props.ignore(&[
            "rr_depth",
            "samples_per_pass",
            "timeout",
            "emitter_samples",
            "bsdf_samples",
            "shading_samples",
        ]);
        let depth = match ty.as_str() {
            "path" | "volpath" | "volpathmis" | "prb" | "prb_basic" | "prbvolpath"
            | "direct_projective" | "prb_projective" | "ptracer" => {
                match props.integer(src, "max_depth")? {
                    None | Some((-1, _)) => None,
                    Some((d, n)) if d < -1 => {
                        return Err(src.invalid(
                            n,
                            format!("max_depth {d} of {what} must be -1 (no limit) or >= 0"),
                        ))
                    }
                    Some((0, n)) => {
                        self.approximate(
                            &src.place(n),
                            &what,
                            "has max_depth 0 (Mitsuba renders a black image)",
                            "max_depth 1 (the emitters alone)",
                        )?;
                        Some(1)
                    }
                    Some((d, _)) => Some(d.min(i64::from(u32::MAX)) as u32),
                }
            }
            "direct" => Some(2),
            other => {
                self.approximate(
                    &place,
                    &what,
                    &format!(
                        "is a '{other}' integrator; vlf computes radiance with global illumination"
                    ),
                    "a path tracer without a depth limit",
                )?;
                props.ignore_all();
                None
            }
        };
        self.hide_emitters = props.boolean(src, "hide_emitters", false)?;
        if let Some(child) = props.children.first() {
            self.approximate(
                &src.place(*child),
                &format!("<{}> inside {what}", child.tag_name().name()),
                "is not used by vlf",
                "nothing (it is dropped)",
            )?;
        }
        self.warn_unused(src, &props);
        self.integrator = Some((place, depth));
        Ok(())
    }

    fn include(&mut self, src: &Src, node: Node) -> Result<(), MitsubaError> {
        let file = required_attr(src, &self.params, node, "filename")?;
        let path = src.dir.join(&file);
        let canonical = path.canonicalize().unwrap_or_else(|_| path.clone());
        if self.include_stack.contains(&canonical) {
            return Err(src.invalid(
                node,
                format!("'{file}' includes itself (directly or indirectly)"),
            ));
        }
        if self.include_stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(src.invalid(
                node,
                format!("includes nested deeper than {MAX_INCLUDE_DEPTH}"),
            ));
        }
        let xml = std::fs::read_to_string(&path).map_err(|e| {
            src.invalid(
                node,
                format!("cannot read included file '{}': {e}", path.display()),
            )
        })?;
        let name = path.display().to_string();
        let doc = parse_xml(&xml, &name)?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let inner = Src {
            doc: &doc,
            file: &name,
            dir: &dir,
            legacy: false,
        };
        self.include_stack.push(canonical);
        let result = self.document(&inner, doc.root_element());
        self.include_stack.pop();
        result
    }
}

/// Parses XML, turning parser errors into `FILE:LINE:COL` errors.
fn parse_xml<'i>(xml: &'i str, file: &str) -> Result<roxmltree::Document<'i>, MitsubaError> {
    roxmltree::Document::parse(xml).map_err(|e| {
        let pos = e.pos();
        MitsubaError::Xml {
            place: Place {
                file: file.to_string(),
                line: pos.row,
                column: pos.col,
            },
            message: e.to_string(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_scene_loads() {
        let s = demo_scene();
        assert_eq!(s.objects.len(), 7);
        assert_eq!(s.views.len(), 1);
    }

    #[test]
    fn substitution() {
        let p = Params::new([("a".to_string(), "1".to_string())].into_iter().collect());
        assert!(!p.was_used("a"));
        p.mark_mentions("no parameter, $b, $ and $_x");
        assert!(!p.was_used("a"));
        assert_eq!(p.substitute("x$a y $a").unwrap(), "x1 y 1");
        assert!(p.was_used("a"));
        assert!(p.substitute("$b").is_err());
        assert_eq!(p.substitute("cost $").unwrap(), "cost $");
        let q = Params::new([("n".to_string(), "4".to_string())].into_iter().collect());
        q.mark_mentions("value $n, $nn");
        assert!(q.was_used("n"));
    }

    #[test]
    fn define_arguments() {
        assert_eq!(parse_define("a_1=x=y"), Ok(("a_1".into(), "x=y".into())));
        assert_eq!(parse_define("a="), Ok(("a".into(), String::new())));
        assert!(parse_define("novalue").unwrap_err().contains("NAME=VALUE"));
        assert!(parse_define("=3")
            .unwrap_err()
            .contains("not a parameter name"));
        assert!(parse_define("a-b=3")
            .unwrap_err()
            .contains("not a parameter name"));
    }

    #[test]
    fn snake_case_names() {
        assert_eq!(parse::snake_case("toWorld"), "to_world");
        assert_eq!(parse::snake_case("fov"), "fov");
    }
}
