//! Triangle meshes in the farm's local frame (x east, y north, z up,
//! metres), built from a few primitives: quads, boxes, extruded polygons,
//! ellipsoids and cones.
//!
//! Every vertex carries its colour and the id of the thing it belongs to (see
//! [`Id`]), so one draw call renders colour and the id mask at once. This
//! module only builds vertex data; it never touches the GPU.

use bytemuck::{Pod, Zeroable};
use glam::{Mat3, Vec2, Vec3};

/// What a pixel shows, in the id mask: class in the top 8 bits, instance in
/// the low 24 (deer are numbered from 1 in the order of the scene's list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Id(pub u32);

/// Semantic classes of the id mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum Class {
    /// Nothing: sky or beyond the far plane.
    Sky = 0,
    /// Grass, soil, the ground under the crop.
    Ground = 1,
    /// Crop plants.
    Crop = 2,
    /// Trees and the tree line.
    Tree = 3,
    /// Buildings and greenhouses.
    Building = 4,
    /// The dock pad.
    Dock = 5,
    /// The ArUco marker on the pad.
    Marker = 6,
    /// A deer.
    Deer = 7,
    /// Another animal (turkey, dog, fox, cow) or a person: never labelled,
    /// there so the detector learns what is not a deer.
    Animal = 8,
}

impl Id {
    /// The id of instance `instance` of `class`.
    pub fn new(class: Class, instance: u32) -> Id {
        Id((class as u32) << 24 | (instance & 0x00ff_ffff))
    }

    /// The class, if the top byte is a known one.
    pub fn class(self) -> Option<Class> {
        Some(match self.0 >> 24 {
            0 => Class::Sky,
            1 => Class::Ground,
            2 => Class::Crop,
            3 => Class::Tree,
            4 => Class::Building,
            5 => Class::Dock,
            6 => Class::Marker,
            7 => Class::Deer,
            8 => Class::Animal,
            _ => return None,
        })
    }

    /// The instance number.
    pub fn instance(self) -> u32 {
        self.0 & 0x00ff_ffff
    }
}

/// One vertex as the shader reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    /// Position, local metres.
    pub pos: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
    /// Linear RGB albedo, 0..1.
    pub color: [f32; 3],
    /// [`Id`] bits.
    pub id: u32,
    /// Material: see [`material`].
    pub material: u32,
}

/// Materials the shader knows (see [`Vertex::material`]).
pub mod material {
    /// Flat colour.
    pub const PLAIN: u32 = 0;
    /// Soil and grass noise by world position.
    pub const GROUND: u32 = 1;
    /// Leaf clumps.
    pub const FOLIAGE: u32 = 2;
    /// Fine coat noise.
    pub const FUR: u32 = 3;
    /// Greenhouse film: pale and bright.
    pub const GLASS: u32 = 4;
    /// Field ground whose large-scale patches are already in the vertex
    /// colours: only the fine tufts are added.
    pub const FIELD: u32 = 5;
    /// An animal's eye: dark by day, and shining back the infrared
    /// illuminator at night (the tapetum).
    pub const EYE: u32 = 6;
}

/// A growing triangle list.
#[derive(Debug, Default, Clone)]
pub struct Mesh {
    /// Vertices, three per triangle.
    pub vertices: Vec<Vertex>,
}

/// A group of triangles with its bounding box (see [`Mesh::tiled`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// Lowest corner, local metres.
    pub min: Vec3,
    /// Highest corner.
    pub max: Vec3,
    /// Its vertices in the tiled mesh.
    pub vertices: std::ops::Range<u32>,
}

/// What the next primitives are painted with.
#[derive(Debug, Clone, Copy)]
pub struct Paint {
    /// Albedo.
    pub color: Vec3,
    /// Id.
    pub id: Id,
    /// Material.
    pub material: u32,
}

impl Mesh {
    /// An empty mesh.
    pub fn new() -> Mesh {
        Mesh::default()
    }

    /// Triangles so far.
    pub fn triangles(&self) -> usize {
        self.vertices.len() / 3
    }

    /// The triangles regrouped by `tile_m` square tiles of their centroids,
    /// with each tile's bounding box and vertex range, so a renderer can
    /// skip tiles outside the view.
    pub fn tiled(&self, tile_m: f32) -> (Mesh, Vec<Tile>) {
        let mut keyed: Vec<((i32, i32), usize)> = self
            .vertices
            .chunks_exact(3)
            .enumerate()
            .map(|(k, t)| {
                let c = (Vec3::from_array(t[0].pos)
                    + Vec3::from_array(t[1].pos)
                    + Vec3::from_array(t[2].pos))
                    / 3.0;
                (
                    ((c.x / tile_m).floor() as i32, (c.y / tile_m).floor() as i32),
                    k,
                )
            })
            .collect();
        keyed.sort();
        let mut out = Mesh::new();
        let mut tiles: Vec<Tile> = Vec::new();
        let mut current = None;
        for (key, k) in keyed {
            if current != Some(key) {
                current = Some(key);
                let at = out.vertices.len() as u32;
                tiles.push(Tile {
                    min: Vec3::splat(f32::INFINITY),
                    max: Vec3::splat(f32::NEG_INFINITY),
                    vertices: at..at,
                });
            }
            let Some(tile) = tiles.last_mut() else {
                continue;
            };
            for v in &self.vertices[k * 3..k * 3 + 3] {
                tile.min = tile.min.min(Vec3::from_array(v.pos));
                tile.max = tile.max.max(Vec3::from_array(v.pos));
                out.vertices.push(*v);
            }
            tile.vertices.end += 3;
        }
        (out, tiles)
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &Mesh) {
        self.vertices.extend_from_slice(&other.vertices);
    }

    /// One triangle with a flat normal (counter-clockwise seen from outside).
    pub fn tri(&mut self, p: &Paint, a: Vec3, b: Vec3, c: Vec3) {
        let n = (b - a).cross(c - a).normalize_or_zero();
        self.tri_n(p, [a, b, c], [n, n, n]);
    }

    /// One triangle with per-vertex normals.
    pub fn tri_n(&mut self, p: &Paint, v: [Vec3; 3], n: [Vec3; 3]) {
        for k in 0..3 {
            self.vertices.push(Vertex {
                pos: v[k].to_array(),
                normal: n[k].to_array(),
                color: p.color.to_array(),
                id: p.id.0,
                material: p.material,
            });
        }
    }

    /// A quad a-b-c-d (counter-clockwise seen from outside).
    pub fn quad(&mut self, p: &Paint, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
        self.tri(p, a, b, c);
        self.tri(p, a, c, d);
    }

    /// A flat upward-facing rectangle at height `z` with a colour at each
    /// corner (min, (max.x, min.y), max, (min.x, max.y)), blended across.
    pub fn rect_colors(&mut self, p: &Paint, min: Vec2, max: Vec2, z: f32, colors: [Vec3; 4]) {
        let c = [
            Vec3::new(min.x, min.y, z),
            Vec3::new(max.x, min.y, z),
            Vec3::new(max.x, max.y, z),
            Vec3::new(min.x, max.y, z),
        ];
        for [i, j, k] in [[0, 1, 2], [0, 2, 3]] {
            for q in [i, j, k] {
                self.vertices.push(Vertex {
                    pos: c[q].to_array(),
                    normal: Vec3::Z.to_array(),
                    color: colors[q].to_array(),
                    id: p.id.0,
                    material: p.material,
                });
            }
        }
    }

    /// A flat horizontal rectangle at height `z`, facing up.
    pub fn rect(&mut self, p: &Paint, min: Vec2, max: Vec2, z: f32) {
        self.quad(
            p,
            Vec3::new(min.x, min.y, z),
            Vec3::new(max.x, min.y, z),
            Vec3::new(max.x, max.y, z),
            Vec3::new(min.x, max.y, z),
        );
    }

    /// A vertical prism over a counter-clockwise ring from `z0` to `z1`,
    /// with walls and a flat top (the top as a fan: rings should be convex
    /// or star-shaped around their first vertex, as building outlines are).
    pub fn prism(&mut self, p: &Paint, ring: &[Vec2], z0: f32, z1: f32) {
        let n = ring.len();
        if n < 3 {
            return;
        }
        for i in 0..n {
            let a = ring[i];
            let b = ring[(i + 1) % n];
            self.quad(p, a.extend(z0), b.extend(z0), b.extend(z1), a.extend(z1));
        }
        self.fan(p, ring, z1);
    }

    /// A gabled roof over a ring's bounding box rotated to its longest edge,
    /// from eave height `z0` up to ridge height `z1`.
    pub fn gable(&mut self, p: &Paint, ring: &[Vec2], z0: f32, z1: f32) {
        let Some((axis, across, c, half_len, half_w)) = oriented_box(ring) else {
            return;
        };
        let corner = |s: f32, t: f32| c + axis * (s * half_len) + across * (t * half_w);
        let (a, b, cc, d) = (
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        );
        let r0 = corner(-1.0, 0.0).extend(z1);
        let r1 = corner(1.0, 0.0).extend(z1);
        self.quad(p, a.extend(z0), b.extend(z0), r1, r0);
        self.quad(p, cc.extend(z0), d.extend(z0), r0, r1);
        self.tri(p, b.extend(z0), cc.extend(z0), r1);
        self.tri(p, d.extend(z0), a.extend(z0), r0);
    }

    /// A fan over a ring at height `z`, facing up.
    pub fn fan(&mut self, p: &Paint, ring: &[Vec2], z: f32) {
        for i in 1..ring.len().saturating_sub(1) {
            self.tri(
                p,
                ring[0].extend(z),
                ring[i].extend(z),
                ring[i + 1].extend(z),
            );
        }
    }

    /// An ellipsoid with semi-axes `radii` (in its own frame), rotated by
    /// `rot` and centred at `c`, with smooth normals. `seg` segments around,
    /// `seg / 2` from pole to pole.
    pub fn ellipsoid(&mut self, p: &Paint, c: Vec3, radii: Vec3, rot: Mat3, seg: u32) {
        let rings = (seg / 2).max(2);
        let point = |i: u32, j: u32| {
            let th = std::f32::consts::PI * i as f32 / rings as f32;
            let ph = std::f32::consts::TAU * j as f32 / seg as f32;
            let s = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            let pos = c + rot * (s * radii);
            let normal = (rot * (s / radii)).normalize_or_zero();
            (pos, normal)
        };
        for i in 0..rings {
            for j in 0..seg {
                let (a, na) = point(i, j);
                let (b, nb) = point(i + 1, j);
                let (cc, nc) = point(i + 1, j + 1);
                let (d, nd) = point(i, j + 1);
                if i + 1 < rings || i == 0 {
                    self.tri_n(p, [a, b, cc], [na, nb, nc]);
                }
                if i > 0 {
                    self.tri_n(p, [a, cc, d], [na, nc, nd]);
                }
            }
        }
    }

    /// An upright cone (or frustum with `r1 > 0`) from `base` up `h`.
    pub fn cone(&mut self, p: &Paint, base: Vec3, r0: f32, r1: f32, h: f32, seg: u32) {
        let slope = (r0 - r1) / h.max(1e-3);
        for j in 0..seg {
            let a0 = std::f32::consts::TAU * j as f32 / seg as f32;
            let a1 = std::f32::consts::TAU * (j + 1) as f32 / seg as f32;
            let d0 = Vec3::new(a0.cos(), a0.sin(), 0.0);
            let d1 = Vec3::new(a1.cos(), a1.sin(), 0.0);
            let n0 = (d0 + Vec3::Z * slope).normalize();
            let n1 = (d1 + Vec3::Z * slope).normalize();
            let top = base + Vec3::Z * h;
            if r1 > 0.0 {
                self.tri_n(
                    p,
                    [base + d0 * r0, base + d1 * r0, top + d1 * r1],
                    [n0, n1, n1],
                );
                self.tri_n(
                    p,
                    [base + d0 * r0, top + d1 * r1, top + d0 * r1],
                    [n0, n1, n0],
                );
            } else {
                let nm = (n0 + n1).normalize();
                self.tri_n(p, [base + d0 * r0, base + d1 * r0, top], [n0, n1, nm]);
            }
        }
    }

    /// A capsule-like limb: an elongated ellipsoid from `a` to `b` with
    /// radius `r`.
    pub fn limb(&mut self, p: &Paint, a: Vec3, b: Vec3, r: f32, seg: u32) {
        let d = b - a;
        let len = d.length();
        if len < 1e-4 {
            return;
        }
        let z = d / len;
        let x = z.any_orthonormal_vector();
        let y = z.cross(x);
        let rot = Mat3::from_cols(x, y, z);
        self.ellipsoid(
            p,
            (a + b) * 0.5,
            Vec3::new(r, r, len * 0.5 + r * 0.5),
            rot,
            seg,
        );
    }
}

/// The bounding box of a ring aligned with its longest edge: (axis, across,
/// centre, half length, half width).
fn oriented_box(ring: &[Vec2]) -> Option<(Vec2, Vec2, Vec2, f32, f32)> {
    let n = ring.len();
    if n < 3 {
        return None;
    }
    let mut best = (0.0f32, Vec2::X);
    for i in 0..n {
        let e = ring[(i + 1) % n] - ring[i];
        if e.length() > best.0 {
            best = (e.length(), e / e.length());
        }
    }
    let axis = best.1;
    let across = axis.perp();
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for p in ring {
        let q = Vec2::new(p.dot(axis), p.dot(across));
        lo = lo.min(q);
        hi = hi.max(q);
    }
    let mid = (lo + hi) * 0.5;
    let c = axis * mid.x + across * mid.y;
    Some((axis, across, c, (hi.x - lo.x) * 0.5, (hi.y - lo.y) * 0.5))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip() {
        let id = Id::new(Class::Deer, 42);
        assert_eq!(id.class(), Some(Class::Deer));
        assert_eq!(id.instance(), 42);
        assert_eq!(Id(0).class(), Some(Class::Sky));
        assert_eq!(Id(0xff00_0000).class(), None);
    }

    #[test]
    fn tiling_keeps_every_triangle_inside_its_box() {
        let mut m = Mesh::new();
        let p = Paint {
            color: Vec3::ONE,
            id: Id(1),
            material: 0,
        };
        for k in 0..50 {
            let c = Vec3::new(k as f32 * 7.3 - 100.0, (k * k) as f32 % 90.0 - 40.0, 0.0);
            m.ellipsoid(&p, c, Vec3::splat(1.5), Mat3::IDENTITY, 8);
        }
        let (t, tiles) = m.tiled(32.0);
        assert_eq!(t.vertices.len(), m.vertices.len());
        let covered: u32 = tiles.iter().map(|x| x.vertices.len() as u32).sum();
        assert_eq!(covered as usize, m.vertices.len());
        for tile in &tiles {
            for v in &t.vertices[tile.vertices.start as usize..tile.vertices.end as usize] {
                let q = Vec3::from_array(v.pos);
                assert!(q.cmpge(tile.min).all() && q.cmple(tile.max).all());
            }
        }
    }

    #[test]
    fn ellipsoid_is_closed_and_outward() {
        let mut m = Mesh::new();
        let p = Paint {
            color: Vec3::ONE,
            id: Id(1),
            material: 0,
        };
        let c = Vec3::new(1.0, 2.0, 3.0);
        m.ellipsoid(&p, c, Vec3::new(1.0, 0.5, 0.3), Mat3::IDENTITY, 16);
        for t in m.vertices.chunks(3) {
            let [a, b, cc] = [t[0].pos, t[1].pos, t[2].pos].map(Vec3::from_array);
            let n = (b - a).cross(cc - a);
            let centroid = (a + b + cc) / 3.0;
            // Every triangle faces away from the centre (counter-clockwise
            // from outside), so back-face culling keeps the right side.
            assert!(n.dot(centroid - c) >= -1e-6, "inward triangle");
        }
    }
}
