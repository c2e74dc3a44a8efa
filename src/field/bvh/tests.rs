//! The hierarchy against brute force, and the normals it reports.

use super::*;
use crate::scene::{Material, Mesh, Object};

/// A tiny deterministic generator for test rays.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn vec(&mut self, scale: f32) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next()) * 2.0 * scale - scale
    }
}

fn object(name: &str, shape: Shape) -> Object {
    Object {
        name: name.into(),
        shape,
        material: Material::default(),
        two_sided: false,
    }
}

fn test_scene(rng: &mut Lcg) -> Scene {
    let mut objects = Vec::new();
    for i in 0..20 {
        objects.push(object(
            &format!("s{i}"),
            Shape::Sphere {
                center: rng.vec(2.0),
                radius: 0.05 + 0.3 * rng.next(),
            },
        ));
    }
    for i in 0..10 {
        objects.push(object(
            &format!("r{i}"),
            Shape::Rectangle {
                origin: rng.vec(2.0),
                edge_u: rng.vec(0.8),
                edge_v: rng.vec(0.8),
            },
        ));
    }
    // An axis-aligned rectangle: a flat bounding box.
    objects.push(object(
        "floor",
        Shape::Rectangle {
            origin: Vec3::new(-2.0, -2.0, -2.0),
            edge_u: Vec3::new(4.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, 4.0),
        },
    ));
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in 0..300u32 {
        let a = rng.vec(2.0);
        positions.extend([a, a + rng.vec(0.3), a + rng.vec(0.3)]);
        triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
    }
    let mut mesh = Mesh {
        positions,
        normals: None,
        triangles,
    };
    mesh.compute_smooth_normals();
    objects.push(object("mesh", Shape::Mesh(mesh)));
    Scene::new(objects, vec![]).expect("valid test scene")
}

fn brute_force(bvh: &Bvh, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut t_best = t_max;
    for (i, test) in bvh.tests.iter().enumerate() {
        if let Some(c) = test.intersect(origin, dir, 0.0, t_best) {
            t_best = c.t;
            best = Some(bvh.hit(i, origin, dir, (c.t, c.s, c.r)));
        }
    }
    best
}

#[test]
fn agrees_with_brute_force_on_random_rays() {
    let mut rng = Lcg(7);
    let scene = test_scene(&mut rng);
    let bvh = Bvh::build(&scene);
    assert_eq!(bvh.primitive_count(), scene.primitive_count());
    let mut hits = 0;
    for i in 0..20_000 {
        let origin = rng.vec(3.0);
        // Half the rays aim into the cluster of primitives, half go anywhere.
        let mut dir = if i % 2 == 0 {
            rng.vec(2.0) - origin
        } else {
            rng.vec(1.0)
        };
        if i % 7 == 0 {
            dir.y = 0.0; // some rays parallel to a plane of the floor's box
        }
        let t_max = if i % 3 == 0 {
            1.0 + rng.next() * 3.0
        } else {
            f32::INFINITY
        };
        let want = brute_force(&bvh, origin, dir, t_max);
        let got = bvh.intersect(origin, dir, t_max);
        match (want, got) {
            (None, None) => {}
            (Some(w), Some(g)) => {
                hits += 1;
                assert!(
                    (w.t - g.t).abs() <= 1e-5 * w.t.max(1.0),
                    "ray {i}: {w:?} vs {g:?}"
                );
                if w.t != g.t {
                    continue; // a tie between two primitives at the same distance
                }
                assert_eq!((w.object, w.primitive), (g.object, g.primitive), "ray {i}");
                assert_eq!(w.geometric_normal, g.geometric_normal);
            }
            (w, g) => panic!("ray {i}: brute force {w:?}, bvh {g:?}"),
        }
        assert_eq!(bvh.occluded(origin, dir, t_max), got.is_some(), "ray {i}");
    }
    assert!(
        hits > 5_000,
        "only {hits} hits: the test rays miss too often"
    );
}

/// `nearest_accepted` with a lower bound and a filter is the nearest
/// crossing beyond the bound among the primitives the filter takes.
#[test]
fn the_nearest_accepted_crossing_skips_what_is_refused() {
    let mut rng = Lcg(11);
    let scene = test_scene(&mut rng);
    let primitives = crate::field::primitive::primitives_of(&scene);
    let bvh = Bvh::visibility_of(&primitives);
    // (Without the vertex normals it holds less.)
    assert!(bvh.memory_bytes() < Bvh::from_primitives(&primitives).memory_bytes());
    let mut found = 0;
    for i in 0..5_000 {
        let origin = rng.vec(3.0);
        let dir = (rng.vec(2.0) - origin).normalize();
        let t_min = rng.next();
        // Refuse every third primitive.
        let refused = |p: u32| p % 3 == (i % 3) as u32;
        let want = primitives
            .iter()
            .enumerate()
            .filter(|(p, _)| !refused(*p as u32))
            .filter_map(|(p, prim)| {
                Some((p as u32, prim.intersect(origin, dir, t_min, f32::INFINITY)?))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let got = bvh.nearest_accepted(origin, dir, (t_min, f32::INFINITY), |p, _| !refused(p));
        match (want, got) {
            (None, None) => {}
            (Some((wp, wt)), Some((gp, gt))) => {
                found += 1;
                assert!(
                    (wt - gt).abs() <= 1e-5 * wt.max(1.0),
                    "ray {i}: {want:?} vs {got:?}"
                );
                assert!(wt != gt || wp == gp || !refused(gp), "ray {i}");
            }
            _ => panic!("ray {i}: every primitive {want:?}, hierarchy {got:?}"),
        }
    }
    assert!(found > 1_000, "only {found} rays met something");
}

#[test]
fn normals_follow_the_conventions() {
    let mut mesh = Mesh {
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        normals: Some(vec![Vec3::NEG_Z; 3]), // opposite to the winding
        triangles: vec![[0, 1, 2]],
    };
    let rect = Shape::Rectangle {
        origin: Vec3::new(0.0, 0.0, -1.0),
        edge_u: Vec3::Y,
        edge_v: Vec3::X,
    };
    mesh.positions.iter_mut().for_each(|p| p.z += 1.0);
    let scene = Scene::new(
        vec![
            object("tri", Shape::Mesh(mesh)),
            object("rect", rect),
            object(
                "ball",
                Shape::Sphere {
                    center: Vec3::new(5.0, 0.0, 0.0),
                    radius: 1.0,
                },
            ),
        ],
        vec![],
    )
    .unwrap();
    let bvh = Bvh::build(&scene);
    let o = Vec3::new(0.2, 0.2, 3.0);
    let tri = bvh.intersect(o, Vec3::NEG_Z, f32::INFINITY).unwrap();
    assert_eq!((tri.object, tri.primitive), (0, 0));
    assert!((tri.t - 2.0).abs() < 1e-6);
    assert_eq!(tri.geometric_normal, Vec3::Z);
    assert_eq!(tri.shading_normal, Vec3::Z); // flipped to the winding's side
    let rect = bvh
        .intersect(Vec3::new(0.2, 0.2, 0.0), Vec3::NEG_Z, f32::INFINITY)
        .unwrap();
    assert_eq!(rect.object, 1);
    assert_eq!(rect.geometric_normal, Vec3::NEG_Z); // Y x X
    let ball = bvh
        .intersect(Vec3::new(5.0, 0.0, 3.0), Vec3::NEG_Z, f32::INFINITY)
        .unwrap();
    assert_eq!(ball.object, 2);
    assert!((ball.geometric_normal - Vec3::Z).length() < 1e-6);
    // From inside, the sphere's far side is hit and the normal still points out.
    let inside = bvh
        .intersect(Vec3::new(5.0, 0.0, 0.0), Vec3::X, f32::INFINITY)
        .unwrap();
    assert!((inside.t - 1.0).abs() < 1e-6 && (inside.geometric_normal - Vec3::X).length() < 1e-6);
    assert!(bvh.intersect(o, Vec3::NEG_Z, 1.5).is_none());
    assert!(!bvh.occluded(o, Vec3::NEG_Z, 1.5));
}

/// A packet of rays finds what each of its rays finds alone: packets of a
/// pinhole's coherent rays, of rays from scattered origins, and partly
/// filled ones.
#[test]
fn a_packet_finds_what_each_of_its_rays_finds_alone() {
    let mut rng = Lcg(23);
    let scene = test_scene(&mut rng);
    let primitives = crate::field::primitive::primitives_of(&scene);
    let bvh = Bvh::visibility_of(&primitives);
    let (mut rays_met, mut packets) = (0, 0);
    for i in 0..2_000 {
        let len = if i % 5 == 0 { 1 + i % PACKET } else { PACKET };
        let eye = rng.vec(3.0);
        let aim = rng.vec(1.5) - eye;
        let rays: Vec<(Vec3, Vec3)> = (0..len)
            .map(|_| {
                if i % 2 == 0 {
                    // A tile of a pinhole's rays: one origin, close directions.
                    (eye, (aim + rng.vec(0.05)).normalize())
                } else {
                    let o = rng.vec(3.0);
                    (o, (rng.vec(2.0) - o).normalize())
                }
            })
            .collect();
        let t_min = if i % 3 == 0 { rng.next() } else { 1e-4 };
        let mut found = vec![None; len];
        bvh.nearest_of_packet(&rays, t_min, &mut found);
        packets += 1;
        for (r, (&(o, d), got)) in rays.iter().zip(&found).enumerate() {
            let alone = bvh.nearest_accepted(o, d, (t_min, f32::INFINITY), |_, _| true);
            match (alone, *got) {
                (None, None) => {}
                (Some((ap, at)), Some((gp, gt))) => {
                    rays_met += 1;
                    assert_eq!(at, gt, "packet {i} ray {r}: {alone:?} vs {got:?}");
                    // The packet's primitive is crossed there (another
                    // one only in a tie, on a shared edge).
                    let crossed = primitives[gp as usize].intersect(o, d, t_min, f32::INFINITY);
                    assert!(
                        crossed.is_some_and(|t| (t - gt).abs() <= 1e-5 * gt.max(1.0)),
                        "packet {i} ray {r}: {crossed:?} against {gt}"
                    );
                    assert!(ap == gp || at == gt, "packet {i} ray {r}");
                }
                _ => panic!("packet {i} ray {r}: alone {alone:?}, in the packet {got:?}"),
            }
        }
    }
    assert!(
        rays_met > 5_000,
        "only {rays_met} of {packets} packets' rays met something"
    );
}
