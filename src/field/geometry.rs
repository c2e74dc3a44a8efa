//! The field's geometry as a whole: the grid, the subfields, the
//! primitives and their surfaces, the diffuse elements and their links,
//! the memory a build of it needs, and the look-ups from points to cells.

use super::directions::DirectionSet;
use super::elements::{
    bilinear_footprint, find_element, planar_element_tables, ElementTable, Elements,
};
use super::primitive::{primitives_of, PrimKind, Primitive};
use super::raster::{planar_normals, rasterise_subfield};
use super::rims::{RimBands, Rims};
use super::store::{LazySubfields, SubRef};
use super::subfield::Subfield;
use super::{floor_i32, textures, FieldParams, Grid, NO_ELEMENT, SAME};
use crate::scene::{Material, Scene};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// The field's geometry: directions, grid, primitives, subfields and elements.
#[derive(Debug, Clone)]
pub struct FieldGeometry {
    /// Resolution.
    pub params: FieldParams,
    /// The ray grid.
    pub grid: Grid,
    /// The hemicube directions.
    pub directions: DirectionSet,
    /// Primitives, indexed by the ids stored in T-intersections.
    pub primitives: Vec<Primitive>,
    /// Materials, indexed by object id.
    pub materials: Vec<Material>,
    /// One subfield per direction, held in memory: every subfield of a
    /// build and of a loaded field that fits, none of a field read on first
    /// use ([`Self::lazy`]). Read them through [`Self::subfield`].
    pub subfields: Vec<Subfield>,
    /// The subfields of a field read from its file on first use, into a
    /// cache bounded by a memory budget (`None`: all are held in
    /// [`Self::subfields`]).
    pub lazy: Option<Arc<LazySubfields>>,
    /// The subfields' split between the processes of an MPI build (`None`:
    /// this process holds them all); a subfield another process holds is
    /// empty here.
    pub partition: Option<Arc<super::partition::Partition>>,
    /// The diffuse elements.
    pub elements: Elements,
    /// Per primitive, its surface: object and side (`object << 1 | flipped`).
    /// T-intersections of one surface are interchangeable for look-ups.
    pub surfaces: Vec<u32>,
    /// Which stored rays lie beside a surface's edge (derived on first use).
    pub rims: Rims,
    /// Per primitive, the plane of a planar primitive: front normal and
    /// `n . p` (all zero for spheres).
    pub planes: Vec<glam::Vec4>,
    /// Per primitive, the direction its elements lie in if it is planar
    /// (`u32::MAX` for spheres, whose normal varies).
    pub element_directions: Vec<u32>,
    /// Per primitive, a sphere's centre and radius, the radius negative
    /// where its front faces inwards (all zero for other primitives): what
    /// rendering reads of a sphere, 16 bytes apart.
    pub spheres: Vec<glam::Vec4>,
    /// Per primitive, the triangles of its mesh across its edges (see
    /// [`crate::field::primitive::neighbours_of`]) and its corners: what lets the
    /// eye walk a dense mesh from a triangle the field sampled to the one a
    /// ray crosses.
    pub mesh: Vec<crate::field::primitive::MeshTriangle>,
    /// Per primitive, the other side of its surface (see
    /// [`crate::field::primitive::twins_of`]): where light refracted through glass
    /// arrives from.
    pub twins: Vec<u32>,
    /// The primitives that emit light, in id order.
    pub emitters: Vec<u32>,
    /// The textures, the uvs of textured primitives and the elements'
    /// albedos (see [`textures`]).
    pub textures: textures::FieldTextures,
    /// The lights that are no surface (point, spot, directional, the
    /// environment).
    pub lights: crate::scene::lights::Lights,
    /// A bounding volume hierarchy over the primitives, built on first use
    /// ([`Self::exact_bvh`]): what the eye's exact visibility casts rays
    /// through.
    pub exact: std::sync::OnceLock<super::bvh::Bvh>,
}

/// What a field's geometry is made of; the rest is derived from it
/// ([`FieldGeometry::assemble`]).
pub struct GeometryParts {
    /// The field's parameters.
    pub params: FieldParams,
    /// The grid of every subfield.
    pub grid: Grid,
    /// The hemicube's directions, one subfield each.
    pub directions: DirectionSet,
    /// The scene's primitives.
    pub primitives: Vec<Primitive>,
    /// The objects' materials.
    pub materials: Vec<Material>,
    /// The subfields.
    pub subfields: Vec<Subfield>,
    /// The diffuse elements (none before linking).
    pub elements: Elements,
    /// The lights that are no surface.
    pub lights: crate::scene::lights::Lights,
}

impl FieldGeometry {
    /// The subfield holding the elements of primitive `prim` around `p`.
    #[inline]
    pub fn element_direction(&self, prim: u32, p: Vec3) -> usize {
        match self.element_directions[prim as usize] {
            u32::MAX => self.directions.nearest(self.normal_at(prim, p)).index as usize,
            k => k as usize,
        }
    }

    /// Front normal of primitive `prim` at `p` (cached for planar primitives).
    #[inline]
    pub fn normal_at(&self, prim: u32, p: Vec3) -> Vec3 {
        let n = self.planes[prim as usize].truncate();
        if n != Vec3::ZERO {
            n
        } else {
            self.primitives[prim as usize].geometric_normal(p)
        }
    }
}

/// The element direction of each planar primitive (`u32::MAX` for spheres).
pub fn element_directions_of(primitives: &[Primitive], dirs: &DirectionSet) -> Vec<u32> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { .. } => u32::MAX,
            _ => dirs.nearest(p.geometric_normal(Vec3::ZERO)).index,
        })
        .collect()
}

/// The planes of planar primitives (zero for spheres).
pub fn planes_of(primitives: &[Primitive]) -> Vec<glam::Vec4> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { .. } => glam::Vec4::ZERO,
            PrimKind::Quad { origin, .. }
            | PrimKind::Triangle {
                corners: [origin, _, _],
                ..
            } => {
                let n = p.geometric_normal(origin);
                n.extend(n.dot(origin))
            }
        })
        .collect()
}

/// The spheres among primitives (see [`FieldGeometry::spheres`]).
pub fn spheres_of(primitives: &[Primitive]) -> Vec<glam::Vec4> {
    primitives
        .iter()
        .map(|p| match p.kind {
            PrimKind::Sphere { center, radius } => {
                center.extend(if p.flipped { -radius } else { radius })
            }
            _ => glam::Vec4::ZERO,
        })
        .collect()
}

/// The surface id of each primitive (see [`FieldGeometry::surfaces`]).
pub fn surfaces_of(primitives: &[Primitive]) -> Vec<u32> {
    primitives.iter().map(surface_of).collect()
}

#[inline]
pub(super) fn surface_of(p: &Primitive) -> u32 {
    (p.object << 1) | p.flipped as u32
}

/// A surface point found in the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Distance along the query ray.
    pub t: f32,
    /// World position.
    pub point: Vec3,
    /// Primitive id.
    pub prim: u32,
}

/// Which of `primitives` (of `scene`) are specular.
pub fn specular_primitives(scene: &Scene, primitives: &[Primitive]) -> Vec<bool> {
    primitives
        .iter()
        .map(|p| scene.objects[p.object as usize].material.is_specular())
        .collect()
}

/// A rough upper estimate of the bytes a build of `scene` at `params` needs,
/// from the surface area (a surface of area `A` meets `A |cos| / h^2` rays per
/// subfield, `|cos|` averaging 1/2).
pub fn estimate_tints(scene: &Scene, params: FieldParams) -> u64 {
    let (_, radius) = scene.bounding_sphere();
    let h = 2.0 * radius as f64 / params.n as f64;
    let area: f64 = scene
        .objects
        .iter()
        .map(|o| o.shape.area() as f64 * if o.two_sided { 2.0 } else { 1.0 })
        .sum();
    let directions = DirectionSet::hemicube(params.m).len() as f64;
    // A primitive covers the cells its projection touches, not only its
    // area: on all six shared scenes at n = 40 to 300 the rasterised count
    // is 2.8-3.0% above the area's.
    pub(super) const EDGE_CELLS: f64 = 1.03;
    (EDGE_CELLS * directions * area / (2.0 * h * h)).ceil() as u64
}

/// Bytes per T-intersection while the geometry is built: depth, primitive,
/// ray starts, and while elements are linked two transient 32-bit arrays
/// (which elements a T-intersection is, and its link).
pub const BUILD_BYTES_PER_TINT: u64 = 14;

/// Bytes per T-intersection of the finished geometry (depth 2, primitive 1,
/// element link 4, ray starts and blocks about 1.2), rounded up.
pub const FIELD_BYTES_PER_TINT: u64 = 10;

impl FieldGeometry {
    /// Rasterises every primitive of `scene` into the subfields of a field of
    /// resolution `params`, then finds the diffuse elements and links every
    /// T-intersection to its element. `progress` is called once per subfield
    /// rasterised and once per subfield linked.
    pub fn build(scene: &Scene, params: FieldParams, progress: &(dyn Fn(u64) + Sync)) -> Self {
        Self::build_shared(scene, params, progress, &crate::share::Alone)
    }

    /// [`Self::build`] by all the processes of `share` together: with more
    /// than one, each rasterises and links only the subfields it holds (a
    /// contiguous run of directions, see
    /// [`super::partition::Partition::by_weight`]) and every one holds
    /// every element; the subfields held have the bytes one process's have.
    pub fn build_shared(
        scene: &Scene,
        params: FieldParams,
        progress: &(dyn Fn(u64) + Sync),
        share: &dyn crate::share::Share,
    ) -> Self {
        let (center, radius) = scene.bounding_sphere();
        let grid = Grid::new(center, radius, params.n);
        let directions = DirectionSet::hemicube(params.m);
        let primitives = primitives_of(scene);
        let partition = (share.ranks() > 1).then(|| {
            let (ranks, rank) = (share.ranks(), share.rank());
            super::partition::Partition::of_scene(scene, &primitives, &directions, rank, ranks).0
        });
        let bounds = scene.bounds();
        let normals = planar_normals(&primitives);
        let subfields: Vec<Subfield> = directions
            .directions()
            .par_iter()
            .enumerate()
            .map(|(k, dir)| {
                if partition.as_ref().is_some_and(|p| !p.holds(k)) {
                    progress(1);
                    return Subfield::default();
                }
                // Depths as the file stores them: a field read back is the field built.
                let sub = rasterise_subfield(&grid, dir, &primitives, &normals, bounds);
                progress(1);
                sub
            })
            .collect();
        let materials = crate::field::primitive::materials_of(scene);
        let mut geometry = FieldGeometry::assemble(GeometryParts {
            params,
            grid,
            directions,
            primitives,
            materials,
            subfields,
            elements: Elements::default(),
            lights: scene.lights.clone(),
        });
        if let Some(mut partition) = partition {
            let held: u64 = geometry.subfields.iter().map(|s| s.len() as u64).sum();
            partition.tints =
                crate::share::gather_words(share, &[held as u32, (held >> 32) as u32])
                    .iter()
                    .map(|w| w[0] as u64 | (w[1] as u64) << 32)
                    .sum();
            geometry.partition = Some(Arc::new(partition));
        }
        geometry.link_elements(progress, share);
        let textures = textures::FieldTextures::of_scene(scene, &geometry.primitives);
        geometry.attach_textures(textures);
        geometry
    }

    /// Whether this process holds subfield `k` (every one but in a
    /// partitioned build, see [`Self::partition`]).
    #[inline]
    pub fn holds(&self, k: usize) -> bool {
        self.partition.as_ref().is_none_or(|p| p.holds(k))
    }

    /// The geometry of `parts`, with the tables derived from its primitives
    /// (element directions, surfaces, planes, spheres, mesh adjacency, glass
    /// twins, emitters) and no textures: what a build and a field file both
    /// hold.
    pub fn assemble(parts: GeometryParts) -> Self {
        let GeometryParts {
            params,
            grid,
            directions,
            primitives,
            materials,
            subfields,
            elements,
            lights,
        } = parts;
        FieldGeometry {
            params,
            grid,
            element_directions: element_directions_of(&primitives, &directions),
            directions,
            surfaces: surfaces_of(&primitives),
            rims: Rims::new(subfields.len()),
            planes: planes_of(&primitives),
            spheres: spheres_of(&primitives),
            mesh: crate::field::primitive::mesh_triangles_of(&primitives),
            twins: crate::field::primitive::twins_of(&primitives),
            emitters: crate::field::primitive::emitters_of(&primitives, &materials),
            primitives,
            materials,
            subfields,
            lazy: None,
            partition: None,
            elements,
            textures: Default::default(),
            lights,
            exact: std::sync::OnceLock::new(),
        }
    }

    /// The hierarchy over the primitives ([`super::bvh::Bvh::visibility_of`]),
    /// built by the first caller: a primitive of a two-sided object stands
    /// for both its sides.
    pub fn exact_bvh(&self) -> &super::bvh::Bvh {
        self.exact
            .get_or_init(|| super::bvh::Bvh::visibility_of(&self.primitives))
    }

    /// At which depths stored ray `(i, j)` of subfield `k` lies beside a
    /// surface's edge (see [`Rims`]; 0: nowhere).
    #[inline]
    pub fn rim_bands(&self, k: usize, i: i32, j: i32) -> RimBands {
        let sub = self.subfield(k);
        match sub.data() {
            Some(data) => data.rim_bands(&self.surfaces, i, j),
            None => self.rims.bands(k, &sub, &self.surfaces, i, j),
        }
    }

    /// Subfield `k`: one held in memory, or read from the field's file
    /// through its cache ([`Self::lazy`]).
    #[inline(always)]
    pub fn subfield(&self, k: usize) -> SubRef<'_> {
        match &self.lazy {
            None => SubRef::Held(&self.subfields[k]),
            Some(lazy) => SubRef::Read(lazy.get(k)),
        }
    }

    /// Number of subfields (one per direction).
    pub fn subfield_count(&self) -> usize {
        self.lazy
            .as_ref()
            .map_or(self.subfields.len(), |lazy| lazy.len())
    }

    /// Total number of T-intersections (of a field read on first use: as
    /// its file states them, checked on load).
    pub fn tint_count(&self) -> u64 {
        if let Some(part) = &self.partition {
            // (All processes' together.)
            return part.tints;
        }
        match &self.lazy {
            None => self.subfields.iter().map(|s| s.len() as u64).sum(),
            Some(lazy) => lazy.heads().iter().map(|h| h.len as u64).sum(),
        }
    }

    /// Total number of stored rays.
    pub fn ray_count(&self) -> u64 {
        match &self.lazy {
            None => self
                .subfields
                .iter()
                .map(|s| (s.cols * s.rows) as u64)
                .sum(),
            Some(lazy) => lazy
                .heads()
                .iter()
                .map(|h| h.cols as u64 * h.rows as u64)
                .sum(),
        }
    }

    /// The world point of T-intersection `t` of ray `(i, j)` in subfield `k`.
    #[inline]
    pub fn tint_point(&self, k: usize, i: i32, j: i32, t: usize) -> Vec3 {
        self.grid
            .point(self.directions.get(k), i, j, self.subfield(k).depth(t))
    }

    /// The direction light leaving T-intersection `t` of subfield `k` travels
    /// along: `+w` when its direction bit says "same", else `-w`.
    #[inline]
    pub fn leaving(&self, k: usize, t: usize) -> Vec3 {
        let w = self.directions.get(k).w;
        if self.subfield(k).along_w(t) {
            w
        } else {
            -w
        }
    }

    /// World point and shading normal of T-intersection `t` of ray `(i, j)` in subfield `k`.
    #[inline]
    pub fn surface_at(&self, k: usize, i: i32, j: i32, t: usize) -> (Vec3, Vec3) {
        let x = self.tint_point(k, i, j, t);
        let prim = &self.primitives[self.subfield(k).primitive(t) as usize];
        (x, prim.shading_normal(x))
    }

    /// The material of primitive `prim` (bit [`SAME`] ignored).
    #[inline]
    pub fn material_of(&self, prim: u32) -> &Material {
        &self.materials[self.primitives[(prim & !SAME) as usize].object as usize]
    }

    /// Finds the elements (pass 1) and links every T-intersection to the
    /// element nearest its point on the same surface side (pass 2).
    pub(super) fn link_elements(
        &mut self,
        progress: &(dyn Fn(u64) + Sync),
        share: &dyn crate::share::Share,
    ) {
        // Only diffuse surfaces receive irradiance: only they get elements.
        let diffuse: Vec<bool> = self
            .primitives
            .iter()
            .map(|p| self.materials[p.object as usize].kd != Vec3::ZERO)
            .collect();
        let (elements, own_ids) = match self.partition {
            None => self.own_elements(&diffuse),
            Some(_) => self.own_elements_shared(&diffuse, share),
        };
        // A planar primitive's elements all lie in one subfield, one per cell:
        // a table by cell finds most links without searching the rays.
        let tables = planar_element_tables(
            &self.grid,
            &self.directions,
            &self.element_directions,
            &elements,
            self.primitives.len(),
        );
        let linking = Linking {
            geo: self,
            diffuse: &diffuse,
            own_ids: &own_ids,
            tables: &tables,
            positions: &elements.position,
        };
        // Pass 2: every T-intersection finds its element.
        let links: Vec<Vec<u32>> = match self.partition {
            Some(_) => self.links_shared(&linking, share, progress),
            None => (0..self.subfields.len())
                .into_par_iter()
                .map(|k| {
                    let link = linking.links_of(k);
                    progress(1);
                    link
                })
                .collect(),
        };
        for (sub, link) in self.subfields.iter_mut().zip(links) {
            sub.set_element_links(link);
        }
        self.elements = elements;
    }

    /// Pass 1 of [`Self::link_elements`]: the T-intersections of diffuse
    /// primitives whose normal rounds to their own subfield's direction are
    /// the elements (planar primitives have one normal, so one element
    /// direction); with, per subfield, each T-intersection's element or
    /// [`NO_ELEMENT`].
    pub(super) fn own_elements(&self, diffuse: &[bool]) -> (Elements, Vec<Vec<u32>>) {
        let (grid, dirs, prims) = (self.grid, &self.directions, &self.primitives);
        let own: Vec<Vec<(u32, Vec3, Vec3)>> = self
            .subfields
            .par_iter()
            .enumerate()
            .map(|(k, sub)| {
                let dir = dirs.get(k);
                let mut list = Vec::new();
                for (i, j, range) in sub.rays() {
                    for t in range {
                        let id = sub.primitive(t) as usize;
                        if !diffuse[id] {
                            continue;
                        }
                        let prim = &prims[id];
                        let p = grid.point(dir, i, j, sub.depth(t));
                        let kn = match self.element_directions[id] {
                            u32::MAX => dirs.nearest(prim.geometric_normal(p)).index,
                            kn => kn,
                        };
                        if kn as usize == k {
                            list.push((t as u32, p, prim.shading_normal(p)));
                        }
                    }
                }
                list
            })
            .collect();
        let mut elements = Elements::default();
        let mut own_ids: Vec<Vec<u32>> = self
            .subfields
            .iter()
            .map(|s| vec![NO_ELEMENT; s.len()])
            .collect();
        for (k, list) in own.into_iter().enumerate() {
            for (t, p, n) in list {
                own_ids[k][t as usize] = elements.len() as u32;
                elements.subfield.push(k as u32);
                elements.tint.push(t);
                elements.position.push(p);
                elements.normal.push(n);
                elements.prim.push(self.subfields[k].primitive(t as usize));
            }
        }
        (elements, own_ids)
    }

    /// The T-intersection of primitive-side `prim` nearest to point `p` on ray
    /// `(i, j)` of subfield `k`, with a depth tolerance.
    #[inline]
    pub fn tint_near(
        &self,
        k: usize,
        i: i32,
        j: i32,
        p: Vec3,
        prim: u32,
        tolerance: f32,
    ) -> Option<usize> {
        let sub = self.subfield(k);
        let range = sub.ray(i, j)?;
        let z = (p - self.grid.center).dot(self.directions.get(k).w);
        self.tint_at_depth(&sub, range, z, prim, tolerance)
    }

    /// The T-intersection of primitive-side `prim`'s surface in `range` (one
    /// ray of `sub`) nearest to depth `z`, within `tolerance`.
    #[inline(always)]
    pub fn tint_at_depth(
        &self,
        sub: &Subfield,
        range: Range<usize>,
        z: f32,
        prim: u32,
        tolerance: f32,
    ) -> Option<usize> {
        let surface = self.surfaces[(prim & !SAME) as usize];
        let mut best = None;
        let mut best_dz = tolerance;
        // Depths are sorted: only the window [z - tolerance, z + tolerance]
        // is visited, so deep rays (many objects) cost no more.
        // Depth is tested before the surface, which costs a look-up; the
        // later one wins a tie.
        for t in sub.window(range, z - tolerance, z + tolerance) {
            let dz = (sub.depth(t) - z).abs();
            if dz <= best_dz && self.surfaces[sub.primitive(t) as usize] == surface {
                best_dz = dz;
                best = Some(t);
            }
        }
        best
    }

    /// The nearest cell `(i, j)` to point `p` in subfield `k`.
    #[inline]
    pub fn nearest_cell(&self, k: usize, p: Vec3) -> (i32, i32) {
        let f = self.grid.to_frame(self.directions.get(k), p);
        (
            floor_i32(self.grid.cell_coord(f.x)),
            floor_i32(self.grid.cell_coord(f.y)),
        )
    }

    /// Bilinear footprint of point `p` in subfield `k`: the four cells around
    /// it and their weights.
    #[inline]
    pub fn bilinear_cells(&self, k: usize, p: Vec3) -> [(i32, i32, f32); 4] {
        let f = self.grid.to_frame(self.directions.get(k), p);
        let u = Vec2::new(
            self.grid.cell_coord(f.x) - 0.5,
            self.grid.cell_coord(f.y) - 0.5,
        );
        bilinear_footprint(u)
    }
}

/// What pass 2 of [`FieldGeometry::link_elements`] reads: which primitives
/// are diffuse, the elements of pass 1 and the planar primitives' tables.
pub(super) struct Linking<'a> {
    pub(super) geo: &'a FieldGeometry,
    pub(super) diffuse: &'a [bool],
    pub(super) own_ids: &'a [Vec<u32>],
    pub(super) tables: &'a [Option<ElementTable>],
    pub(super) positions: &'a [Vec3],
}

impl Linking<'_> {
    /// The element of every T-intersection of subfield `k` ([`NO_ELEMENT`]
    /// on a surface that is not diffuse).
    fn links_of(&self, k: usize) -> Vec<u32> {
        let geo = self.geo;
        let (grid, dirs) = (geo.grid, &geo.directions);
        let sub = &geo.subfields[k];
        let dir = dirs.get(k);
        let mut link = vec![NO_ELEMENT; sub.len()];
        for (i, j, range) in sub.rays() {
            for t in range {
                if self.own_ids[k][t] != NO_ELEMENT {
                    link[t] = self.own_ids[k][t];
                    continue;
                }
                let id = sub.primitive(t);
                if !self.diffuse[id as usize] {
                    continue;
                }
                let p = grid.point(dir, i, j, sub.depth(t));
                link[t] = self.in_table(id, p).unwrap_or_else(|| {
                    let planar = geo.element_directions[id as usize];
                    find_element(
                        &grid,
                        dirs,
                        &geo.primitives[id as usize],
                        &geo.surfaces,
                        (planar != u32::MAX).then_some(planar),
                        &geo.subfields,
                        self.own_ids,
                        p,
                    )
                });
            }
        }
        link
    }

    /// A planar primitive's element for point `p` from its table: the
    /// search's first answer when the nearest ray holds this primitive's
    /// element within a cell.
    pub(super) fn in_table(&self, id: u32, p: Vec3) -> Option<u32> {
        let geo = self.geo;
        let grid = geo.grid;
        let table = self.tables[id as usize].as_ref()?;
        let kn = geo.element_directions[id as usize] as usize;
        let f = grid.to_frame(geo.directions.get(kn), p);
        let e = table.get(
            floor_i32(grid.cell_coord(f.x)),
            floor_i32(grid.cell_coord(f.y)),
        );
        (e != NO_ELEMENT && (self.positions[e as usize] - p).length_squared() <= grid.h * grid.h)
            .then_some(e)
    }
}
