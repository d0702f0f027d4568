//! The farm as 3-D geometry, from its map: ground in patches of crop rows,
//! grass and bare soil, the tree line along the boundary, the map's trees,
//! buildings and greenhouse at their heights, and a dock pad with its ArUco
//! marker at every station.
//!
//! The look (patch layout, crop heights, tree sizes) comes from a seed, so
//! the same seed gives the same farm. Geometry only; drawing is `gpu`'s.

use crate::aruco::Marker;
use crate::mesh::{Class, Id, Mesh, Paint, material};
use glam::{DVec2, Mat3, Vec2, Vec3};
use guard_core::farm::{Farm, Footprint, ObstacleKind};
use guard_core::geometry::{point_outline_distance, triangulate};
use guard_core::rng::Rand;
use serde::{Deserialize, Serialize};

/// Side of a ground cell, metres.
const CELL_M: f64 = 4.0;
/// Side of a ground patch (one crop, grass or soil), metres.
const PATCH_M: f64 = 32.0;
/// Crop row spacing, metres (30 inches, maize and soybean).
const ROW_M: f64 = 0.76;
/// Ground drawn beyond the farm's bounds, metres.
const MARGIN_M: f64 = 300.0;
/// Dock pad side and height, metres.
const PAD_SIDE_M: f32 = 1.2;
const PAD_HEIGHT_M: f32 = 0.15;
/// The dock marker's white above the pad's top, metres.
const MARKER_LIFT_M: f32 = 0.002;
/// Height of the dock tag's black cells above the ground, metres: the
/// pad, the marker's white above it, the black above that. What a camera
/// measures its distance to.
pub const DOCK_TAG_HEIGHT_M: f64 =
    (PAD_HEIGHT_M + MARKER_LIFT_M + crate::aruco::BLACK_LIFT_M) as f64;

/// How the farm should look.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Style {
    /// Seed of the look.
    pub seed: u64,
    /// Share of field patches under crop, 0..1.
    pub crop_share: f64,
    /// Crop height range, metres (each crop patch draws from it).
    pub crop_height_m: [f64; 2],
    /// The dock marker.
    pub marker: Marker,
}

impl Default for Style {
    fn default() -> Self {
        Style {
            seed: 0,
            crop_share: 0.55,
            crop_height_m: [0.25, 1.1],
            marker: Marker::default(),
        }
    }
}

/// What covers the ground at a point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cover {
    /// Crop rows of a height, metres.
    Crop {
        /// Plant height, metres.
        height_m: f64,
    },
    /// Mown grass.
    Grass,
    /// Bare soil.
    Soil,
    /// Outside the farm.
    Outside,
}

/// A farm ready to draw.
#[derive(Debug, Clone)]
pub struct FarmScene {
    /// Every static triangle.
    pub mesh: Mesh,
    /// Bounds of the field, local metres.
    pub bounds: (DVec2, DVec2),
    style: Style,
    covers: Vec<Cover>,
    patches: (usize, usize),
    boundary: Vec<DVec2>,
}

fn paint(class: Class, color: Vec3, material: u32) -> Paint {
    Paint {
        color,
        id: Id::new(class, 0),
        material,
    }
}

fn v2(p: DVec2) -> Vec2 {
    p.as_vec2()
}

impl FarmScene {
    /// Builds the farm's geometry in `style`.
    pub fn build(farm: &Farm, style: &Style) -> FarmScene {
        let mut rng = Rand::new(style.seed, 1);
        let (lo, hi) = farm.boundary.bounds();
        let patches = (
            ((hi.x - lo.x) / PATCH_M).ceil().max(1.0) as usize,
            ((hi.y - lo.y) / PATCH_M).ceil().max(1.0) as usize,
        );
        let crop_row_angle = rng.uniform() * std::f64::consts::PI;
        let mut covers = Vec::with_capacity(patches.0 * patches.1);
        for _ in 0..patches.0 * patches.1 {
            let r = rng.uniform();
            covers.push(if r < style.crop_share {
                let [a, b] = style.crop_height_m;
                Cover::Crop {
                    height_m: a + (b - a) * rng.uniform(),
                }
            } else if r < style.crop_share + (1.0 - style.crop_share) * 0.6 {
                Cover::Grass
            } else {
                Cover::Soil
            });
        }
        let mut scene = FarmScene {
            mesh: Mesh::new(),
            bounds: (lo, hi),
            style: *style,
            covers,
            patches,
            boundary: farm.boundary.outer.clone(),
        };
        let mut mesh = Mesh::new();
        scene.ground(farm, crop_row_angle, &mut mesh);
        tree_line(farm, &mut rng, &mut mesh);
        obstacles(farm, &mut rng, &mut mesh);
        for st in &farm.stations {
            dock(v2(st.position), &style.marker, &mut mesh);
        }
        scene.mesh = mesh;
        scene
    }

    /// A scene with nothing in it (the baseline of the benchmarks).
    pub fn empty() -> FarmScene {
        FarmScene {
            mesh: Mesh::new(),
            bounds: (DVec2::ZERO, DVec2::ONE),
            style: Style::default(),
            covers: vec![Cover::Outside],
            patches: (1, 1),
            boundary: Vec::new(),
        }
    }

    /// The style it was built with.
    pub fn style(&self) -> &Style {
        &self.style
    }

    /// What covers the ground at `p`.
    pub fn cover_at(&self, p: DVec2) -> Cover {
        if !guard_core::geometry::point_in_ring(p, &self.boundary) {
            return Cover::Outside;
        }
        let (lo, _) = self.bounds;
        let i = (((p.x - lo.x) / PATCH_M).floor().max(0.0) as usize).min(self.patches.0 - 1);
        let j = (((p.y - lo.y) / PATCH_M).floor().max(0.0) as usize).min(self.patches.1 - 1);
        self.covers[j * self.patches.0 + i]
    }

    fn ground(&self, farm: &Farm, row_angle: f64, mesh: &mut Mesh) {
        let (lo, hi) = self.bounds;
        let outside = paint(
            Class::Ground,
            Vec3::new(0.07, 0.12, 0.035),
            material::GROUND,
        );
        // The land around the farm, a little below the field cells.
        mesh.rect(
            &outside,
            v2(lo - DVec2::splat(MARGIN_M)),
            v2(hi + DVec2::splat(MARGIN_M)),
            -0.02,
        );
        let grass = paint(Class::Ground, Vec3::new(0.09, 0.16, 0.04), material::GROUND);
        let soil = paint(Class::Ground, Vec3::new(0.16, 0.1, 0.06), material::GROUND);
        let under_crop = paint(Class::Ground, Vec3::new(0.13, 0.1, 0.06), material::GROUND);
        let crop = paint(Class::Crop, Vec3::new(0.07, 0.18, 0.035), material::FOLIAGE);
        let dir = DVec2::new(row_angle.cos(), row_angle.sin());
        let across = dir.perp();
        let nx = ((hi.x - lo.x) / CELL_M).ceil() as usize;
        let ny = ((hi.y - lo.y) / CELL_M).ceil() as usize;
        for j in 0..ny {
            for i in 0..nx {
                let a = lo + DVec2::new(i as f64, j as f64) * CELL_M;
                let b = a + DVec2::splat(CELL_M);
                let c = (a + b) / 2.0;
                // Mown grass around the docks and under buildings.
                let kept_clear = farm
                    .stations
                    .iter()
                    .any(|s| (s.position - c).abs().max_element() < CELL_M * 1.5)
                    || farm
                        .obstacles
                        .iter()
                        .any(|o| o.kind != ObstacleKind::Tree && o.footprint.contains(c));
                let cover = match self.cover_at(c) {
                    Cover::Crop { .. } if kept_clear => Cover::Grass,
                    c => c,
                };
                let p = match cover {
                    Cover::Outside => continue,
                    Cover::Grass => &grass,
                    Cover::Soil => &soil,
                    Cover::Crop { .. } => &under_crop,
                };
                // Crop first, then the ground under it: drawn nearest
                // first, the hidden ground is never shaded.
                if let Cover::Crop { height_m } = cover {
                    // Rows crossing this cell, clipped to it.
                    let t0 = (a - lo).dot(across).min((b - lo).dot(across)).min(
                        (DVec2::new(a.x, b.y) - lo)
                            .dot(across)
                            .min((DVec2::new(b.x, a.y) - lo).dot(across)),
                    );
                    let first = (t0 / ROW_M).floor() as i64;
                    for k in first..first + (CELL_M * 1.5 / ROW_M).ceil() as i64 + 1 {
                        let off = lo + across * (k as f64 * ROW_M);
                        if let Some((s0, s1)) = clip_line(off, dir, a, b) {
                            crop_row(mesh, &crop, off + dir * s0, off + dir * s1, height_m, k);
                        }
                    }
                }
                let corners = [a, DVec2::new(b.x, a.y), b, DVec2::new(a.x, b.y)];
                let colors = corners.map(|q| field_tint(p.color, q, self.style.seed));
                let field = Paint {
                    material: material::FIELD,
                    ..*p
                };
                mesh.rect_colors(&field, v2(a), v2(b), 0.0, colors);
            }
        }
    }
}

/// Value noise in 0..1 with features about `1 / freq` metres across.
fn value_noise(p: DVec2, freq: f64, seed: u64) -> f64 {
    let q = p * freq;
    let (i, f) = (q.floor(), q - q.floor());
    let h = |x: f64, y: f64| {
        let mut v = (x as i64 as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (y as i64 as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
            ^ seed.wrapping_mul(0x1656_67b1_9e37_79f9);
        v ^= v >> 29;
        v = v.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        v ^= v >> 32;
        (v >> 11) as f64 / (1u64 << 53) as f64
    };
    let s = f * f * (DVec2::splat(3.0) - 2.0 * f);
    let a = h(i.x, i.y) + (h(i.x + 1.0, i.y) - h(i.x, i.y)) * s.x;
    let b = h(i.x, i.y + 1.0) + (h(i.x + 1.0, i.y + 1.0) - h(i.x, i.y + 1.0)) * s.x;
    a + (b - a) * s.y
}

/// Ground colour at `q`: drier, paler patches some metres across.
fn field_tint(base: Vec3, q: DVec2, seed: u64) -> Vec3 {
    let coarse = value_noise(q, 0.12, seed);
    let detail = value_noise(q, 0.5, seed ^ 0x55);
    let dry = Vec3::new(0.32, 0.27, 0.16);
    let t = ((coarse - 0.45) / 0.35).clamp(0.0, 1.0) as f32;
    base.lerp(dry, t * t * (3.0 - 2.0 * t) * 0.6) * (0.85 + 0.3 * detail as f32)
}

/// The parameter range where the line `o + t d` is inside the box `a..b`.
fn clip_line(o: DVec2, d: DVec2, a: DVec2, b: DVec2) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for (oc, dc, lo, hi) in [(o.x, d.x, a.x, b.x), (o.y, d.y, a.y, b.y)] {
        if dc.abs() < 1e-12 {
            if oc < lo || oc > hi {
                return None;
            }
        } else {
            let (u, v) = ((lo - oc) / dc, (hi - oc) / dc);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
        }
    }
    (t1 - t0 > 0.05).then_some((t0, t1))
}

/// One stretch of a crop row: a leafy ridge, as wide as the canopy at the
/// ground and peaked at the plants' height, varied along the row (two
/// quads: the renderer is triangle-bound on a CPU).
fn crop_row(mesh: &mut Mesh, p: &Paint, a: DVec2, b: DVec2, height_m: f64, k: i64) {
    let d = (b - a).normalize_or_zero();
    let n = d.perp();
    let wobble = ((k as f64 * 12.9898 + a.x * 0.37 + a.y * 0.11).sin() * 0.15 + 1.0) as f32;
    let h = height_m as f32 * wobble;
    let w = (0.18 + 0.12 * height_m.min(1.5)) as f32;
    let (a, b, n) = (v2(a), v2(b), v2(n));
    let foot = |q: Vec2, s: f32| (q + n * (w * s)).extend(0.0);
    let ridge = |q: Vec2| q.extend(h);
    // Two slopes, wound to face outwards.
    mesh.quad(p, foot(b, 1.0), foot(a, 1.0), ridge(a), ridge(b));
    mesh.quad(p, foot(a, -1.0), foot(b, -1.0), ridge(b), ridge(a));
}

/// A deciduous tree: trunk and two overlapping crown ellipsoids.
fn tree(mesh: &mut Mesh, rng: &mut Rand, at: Vec2, height: f32, crown_r: f32) {
    let trunk = paint(Class::Tree, Vec3::new(0.08, 0.05, 0.03), material::PLAIN);
    let g = 0.8 + 0.4 * rng.uniform() as f32;
    let leaves = paint(
        Class::Tree,
        Vec3::new(0.04 * g, 0.11 * g, 0.025 * g),
        material::FOLIAGE,
    );
    let trunk_h = height * 0.4;
    mesh.cone(
        &trunk,
        at.extend(0.0),
        0.25,
        0.15,
        trunk_h + crown_r * 0.5,
        6,
    );
    let rz = (height - trunk_h) / 2.0;
    let c = at.extend(trunk_h + rz);
    mesh.ellipsoid(
        &leaves,
        c,
        Vec3::new(crown_r, crown_r, rz),
        Mat3::from_rotation_z(rng.uniform() as f32 * 3.0),
        10,
    );
    let off = Vec2::new(rng.uniform() as f32 - 0.5, rng.uniform() as f32 - 0.5) * crown_r;
    mesh.ellipsoid(
        &leaves,
        (at + off).extend(trunk_h + rz * 1.2),
        Vec3::new(crown_r * 0.7, crown_r * 0.7, rz * 0.7),
        Mat3::IDENTITY,
        8,
    );
}

/// Trees along the outside of the boundary, with gaps, two rows deep.
fn tree_line(farm: &Farm, rng: &mut Rand, mesh: &mut Mesh) {
    let ring = &farm.boundary.outer;
    for i in 0..ring.len() {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        let len = a.distance(b);
        let d = (b - a) / len.max(1e-9);
        // Outward normal of a counter-clockwise ring.
        let out = DVec2::new(d.y, -d.x);
        let mut s = rng.uniform() * 4.0;
        while s < len {
            for row in 0..2 {
                if rng.uniform() < 0.25 {
                    continue;
                }
                let depth = 3.0 + row as f64 * 7.0 + rng.uniform() * 3.0;
                let p = a + d * s + out * depth;
                // Keep clear of the field where the boundary turns inward.
                if point_outline_distance(p, ring) < 2.5 || farm.boundary.contains(p) {
                    continue;
                }
                let h = 8.0 + rng.uniform() as f32 * 8.0;
                let r = 2.0 + rng.uniform() as f32 * 2.0;
                tree(mesh, rng, v2(p), h, r);
            }
            s += 5.0 + rng.uniform() * 4.0;
        }
    }
}

/// The map's obstacles at their heights.
fn obstacles(farm: &Farm, rng: &mut Rand, mesh: &mut Mesh) {
    for o in &farm.obstacles {
        let h = o.height_m as f32;
        match (&o.kind, &o.footprint) {
            (ObstacleKind::Tree, Footprint::Circle { center, radius_m }) => {
                tree(mesh, rng, v2(*center), h, *radius_m as f32);
            }
            (ObstacleKind::Tree, Footprint::Polygon(ring)) => {
                // A stand of trees filling the outline.
                let (mut lo, mut hi) = (ring[0], ring[0]);
                for p in ring {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
                let r = ((hi - lo).min_element() / 2.0).clamp(1.5, 4.0);
                let mut y = lo.y + r;
                let mut planted = 0;
                while y <= hi.y - r * 0.5 {
                    let mut x = lo.x + r;
                    while x <= hi.x - r * 0.5 {
                        let p = DVec2::new(x, y);
                        if o.footprint.contains(p) {
                            let hh = h * (0.85 + 0.15 * rng.uniform() as f32);
                            tree(mesh, rng, v2(p), hh, r as f32);
                            planted += 1;
                        }
                        x += r * 1.6;
                    }
                    y += r * 1.6;
                }
                if planted == 0 {
                    let c = ring.iter().copied().sum::<DVec2>() / ring.len() as f64;
                    tree(mesh, rng, v2(c), h, r as f32);
                }
            }
            (kind, fp) => {
                let ring: Vec<Vec2> = fp.outline().into_iter().map(v2).collect();
                let greenhouse = o.name.to_ascii_lowercase().contains("greenhouse");
                let wall = if greenhouse {
                    paint(
                        Class::Building,
                        Vec3::new(0.55, 0.58, 0.56),
                        material::GLASS,
                    )
                } else if *kind == ObstacleKind::Building {
                    paint(Class::Building, Vec3::new(0.35, 0.3, 0.25), material::PLAIN)
                } else {
                    paint(
                        Class::Building,
                        Vec3::new(0.25, 0.25, 0.26),
                        material::PLAIN,
                    )
                };
                let roof = if greenhouse {
                    wall
                } else {
                    paint(
                        Class::Building,
                        Vec3::new(0.12, 0.07, 0.06),
                        material::PLAIN,
                    )
                };
                let eave = if *kind == ObstacleKind::Other {
                    h
                } else {
                    h * 0.7
                };
                walls(mesh, &wall, &ring, eave);
                if *kind == ObstacleKind::Other {
                    flat_top(mesh, &wall, fp, h);
                } else {
                    flat_top(mesh, &roof, fp, eave);
                    mesh.gable(&roof, &ring, eave, h);
                }
            }
        }
    }
}

fn walls(mesh: &mut Mesh, p: &Paint, ring: &[Vec2], h: f32) {
    for i in 0..ring.len() {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        mesh.quad(p, a.extend(0.0), b.extend(0.0), b.extend(h), a.extend(h));
    }
}

fn flat_top(mesh: &mut Mesh, p: &Paint, fp: &Footprint, z: f32) {
    let ring = fp.outline();
    for [a, b, c] in triangulate(&ring) {
        let (a, b, c) = (v2(ring[a]), v2(ring[b]), v2(ring[c]));
        // Facing up, whatever order the triangulation gives.
        if (b - a).perp_dot(c - a) >= 0.0 {
            mesh.tri(p, a.extend(z), b.extend(z), c.extend(z));
        } else {
            mesh.tri(p, a.extend(z), c.extend(z), b.extend(z));
        }
    }
}

/// The dock: a grey pad with V-rails and the marker in the middle.
fn dock(at: Vec2, marker: &Marker, mesh: &mut Mesh) {
    let pad = paint(Class::Dock, Vec3::new(0.3, 0.3, 0.32), material::PLAIN);
    let rail = paint(Class::Dock, Vec3::new(0.5, 0.35, 0.05), material::PLAIN);
    let h = PAD_SIDE_M / 2.0;
    let ring = [
        at + Vec2::new(-h, -h),
        at + Vec2::new(h, -h),
        at + Vec2::new(h, h),
        at + Vec2::new(-h, h),
    ];
    mesh.prism(&pad, &ring, 0.0, PAD_HEIGHT_M);
    for side in [-1.0f32, 1.0] {
        let y = side * (h - 0.08);
        let r = [
            at + Vec2::new(-h, y - 0.03),
            at + Vec2::new(h, y - 0.03),
            at + Vec2::new(h, y + 0.03),
            at + Vec2::new(-h, y + 0.03),
        ];
        mesh.prism(&rail, &r, PAD_HEIGHT_M, PAD_HEIGHT_M + 0.06);
    }
    mesh.append(&marker.mesh(at, Vec2::Y, PAD_HEIGHT_M + MARKER_LIFT_M));
}

#[cfg(test)]
mod tests {
    use super::*;
    use guard_core::farm::geojson::parse_farm;

    /// Every triangle of the farm faces out of the solid it bounds (up for
    /// ground and roofs, away from the row for crop), so back-face culling
    /// never removes a visible face. Checked by the normal against the
    /// direction from the nearest "inside" point: for ground-level
    /// geometry, up; for crop, away from the row's centre line.
    #[test]
    fn crop_rows_and_tops_face_outwards() {
        let mut m = Mesh::new();
        let p = paint(Class::Crop, Vec3::ONE, 0);
        crop_row(
            &mut m,
            &p,
            DVec2::new(0.0, 0.0),
            DVec2::new(4.0, 0.0),
            1.0,
            0,
        );
        for t in m.vertices.chunks(3) {
            let [a, b, c] = [t[0].pos, t[1].pos, t[2].pos].map(Vec3::from_array);
            let n = (b - a).cross(c - a);
            let centroid = (a + b + c) / 3.0;
            let away = Vec3::new(0.0, centroid.y, 0.3);
            assert!(
                n.dot(away) > 0.0,
                "crop face turned inwards: {n:?} at {centroid:?}"
            );
        }
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fixtures/farms/guard-paper.geojson"
        ))
        .expect("fixture");
        let farm = parse_farm(&text).expect("farm");
        let mut top = Mesh::new();
        for o in &farm.obstacles {
            flat_top(&mut top, &p, &o.footprint, 3.0);
        }
        assert!(top.triangles() > 0);
        for t in top.vertices.chunks(3) {
            let [a, b, c] = [t[0].pos, t[1].pos, t[2].pos].map(Vec3::from_array);
            assert!((b - a).cross(c - a).z >= 0.0);
        }
    }

    #[test]
    fn clip_line_keeps_the_inside() {
        let (s0, s1) = clip_line(
            DVec2::new(-1.0, 1.0),
            DVec2::X,
            DVec2::ZERO,
            DVec2::splat(4.0),
        )
        .expect("crosses");
        assert!((s0 - 1.0).abs() < 1e-12 && (s1 - 5.0).abs() < 1e-12);
        assert!(
            clip_line(
                DVec2::new(0.0, 5.0),
                DVec2::X,
                DVec2::ZERO,
                DVec2::splat(4.0)
            )
            .is_none()
        );
    }
}
