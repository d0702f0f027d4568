//! What else is in a field at night: wild turkeys, dogs, foxes and
//! coyotes, cattle, people, hay bales and stumps, drawn so the detector
//! learns what is *not* a deer (they carry [`Class::Animal`] ids and are
//! never labelled); and the woodland clutter a low camera sees at a field's
//! edge: tree trunks, bushes, fallen logs and tall grass, which hide parts
//! of deer (they carry [`Class::Tree`] and [`Class::Crop`] ids).
//!
//! This module builds meshes; it does not decide where things are (the
//! dataset does).

use crate::mesh::{Class, Id, Mesh, Paint, material};
use glam::{Mat3, Vec3};
use serde::Serialize;

/// A kind of distractor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OtherKind {
    /// A wild turkey, sometimes displaying its fan.
    Turkey,
    /// A dog, fox or coyote: a small long-tailed quadruped.
    Canid,
    /// A cow.
    Cow,
    /// A person standing.
    Person,
    /// A round hay bale.
    HayBale,
    /// A tree stump.
    Stump,
    /// A tree trunk rising out of view (woodland).
    Trunk,
    /// A bush: a clump of leaves.
    Bush,
    /// A fallen log.
    Log,
    /// A clump of tall grass or weeds.
    Grass,
}

impl OtherKind {
    /// Every kind.
    pub const ALL: [OtherKind; 6] = [
        OtherKind::Turkey,
        OtherKind::Canid,
        OtherKind::Cow,
        OtherKind::Person,
        OtherKind::HayBale,
        OtherKind::Stump,
    ];
}

/// One distractor in a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Other {
    /// What it is.
    pub kind: OtherKind,
    /// Ground point under its middle, local metres.
    pub position_m: [f64; 2],
    /// Heading, radians counter-clockwise from east.
    pub heading_rad: f64,
    /// Size relative to the kind's usual size.
    pub scale: f64,
    /// Colour variant, 0..1 (coat, plumage, clothes, straw).
    pub tint: f64,
}

impl OtherKind {
    /// Woodland clutter, as against a distractor.
    pub const CLUTTER: [OtherKind; 4] = [
        OtherKind::Trunk,
        OtherKind::Bush,
        OtherKind::Log,
        OtherKind::Grass,
    ];

    /// The id mask's class of this kind.
    pub fn class(self) -> Class {
        match self {
            OtherKind::Trunk | OtherKind::Bush | OtherKind::Log => Class::Tree,
            OtherKind::Grass => Class::Crop,
            _ => Class::Animal,
        }
    }
}

impl Other {
    /// The mesh of distractor number `index`.
    pub fn mesh(&self, index: u32) -> Mesh {
        let id = Id::new(self.kind.class(), index + 1);
        let t = self.tint.clamp(0.0, 1.0) as f32;
        let paint = |color: Vec3, material: u32| Paint {
            color,
            id,
            material,
        };
        let s = self.scale as f32;
        let (sh, ch) = (self.heading_rad as f32).sin_cos();
        let rot = Mat3::from_cols(Vec3::new(ch, sh, 0.0), Vec3::new(-sh, ch, 0.0), Vec3::Z);
        let origin = Vec3::new(self.position_m[0] as f32, self.position_m[1] as f32, 0.0);
        let w = |p: Vec3| origin + rot * (p * s);
        let mut m = Mesh::new();
        let eye = paint(Vec3::splat(0.02), material::EYE);
        match self.kind {
            OtherKind::Turkey => {
                let body = paint(
                    Vec3::new(0.09, 0.07, 0.05).lerp(Vec3::new(0.16, 0.12, 0.07), t),
                    material::FUR,
                );
                let head = paint(Vec3::new(0.55, 0.12, 0.1), material::PLAIN);
                let legs = paint(Vec3::new(0.45, 0.3, 0.25), material::PLAIN);
                m.ellipsoid(
                    &body,
                    w(Vec3::new(0.0, 0.0, 0.48)),
                    Vec3::new(0.28, 0.16, 0.2) * s,
                    rot,
                    12,
                );
                m.limb(
                    &head,
                    w(Vec3::new(0.2, 0.0, 0.58)),
                    w(Vec3::new(0.28, 0.0, 0.8)),
                    0.03 * s,
                    6,
                );
                m.ellipsoid(
                    &head,
                    w(Vec3::new(0.3, 0.0, 0.82)),
                    Vec3::splat(0.04) * s,
                    rot,
                    6,
                );
                if t > 0.6 {
                    // A displaying tom's fan.
                    m.ellipsoid(
                        &body,
                        w(Vec3::new(-0.25, 0.0, 0.62)),
                        Vec3::new(0.04, 0.32, 0.3) * s,
                        rot,
                        12,
                    );
                } else {
                    m.limb(
                        &body,
                        w(Vec3::new(-0.2, 0.0, 0.48)),
                        w(Vec3::new(-0.45, 0.0, 0.38)),
                        0.07 * s,
                        8,
                    );
                }
                for y in [-0.06f32, 0.06] {
                    m.limb(
                        &legs,
                        w(Vec3::new(0.0, y, 0.32)),
                        w(Vec3::new(0.02, y, 0.0)),
                        0.015 * s,
                        5,
                    );
                }
            }
            OtherKind::Canid => {
                let coats = [
                    Vec3::new(0.45, 0.2, 0.06),
                    Vec3::new(0.3, 0.27, 0.2),
                    Vec3::new(0.05, 0.045, 0.04),
                    Vec3::new(0.6, 0.5, 0.32),
                ];
                let c = coats[((t * 3.99) as usize).min(3)];
                let coat = paint(c, material::FUR);
                let pale = paint(c.lerp(Vec3::splat(0.7), 0.5), material::FUR);
                m.ellipsoid(
                    &coat,
                    w(Vec3::new(0.0, 0.0, 0.42)),
                    Vec3::new(0.36, 0.12, 0.14) * s,
                    rot,
                    12,
                );
                m.limb(
                    &coat,
                    w(Vec3::new(0.3, 0.0, 0.46)),
                    w(Vec3::new(0.42, 0.0, 0.58)),
                    0.08 * s,
                    8,
                );
                m.ellipsoid(
                    &coat,
                    w(Vec3::new(0.48, 0.0, 0.6)),
                    Vec3::new(0.1, 0.07, 0.07) * s,
                    rot,
                    8,
                );
                m.ellipsoid(
                    &pale,
                    w(Vec3::new(0.6, 0.0, 0.57)),
                    Vec3::new(0.08, 0.035, 0.035) * s,
                    rot,
                    6,
                );
                for y in [-0.04f32, 0.04] {
                    m.limb(
                        &coat,
                        w(Vec3::new(0.45, y, 0.65)),
                        w(Vec3::new(0.44, y * 1.3, 0.76)),
                        0.025 * s,
                        5,
                    );
                    m.ellipsoid(
                        &eye,
                        w(Vec3::new(0.55, y, 0.63)),
                        Vec3::splat(0.012) * s,
                        rot,
                        5,
                    );
                }
                m.limb(
                    &coat,
                    w(Vec3::new(-0.34, 0.0, 0.45)),
                    w(Vec3::new(-0.62, 0.0, 0.25)),
                    0.06 * s,
                    8,
                );
                for (x, y) in [
                    (0.25f32, 0.07f32),
                    (0.25, -0.07),
                    (-0.25, 0.07),
                    (-0.25, -0.07),
                ] {
                    m.limb(
                        &coat,
                        w(Vec3::new(x, y, 0.36)),
                        w(Vec3::new(x, y, 0.0)),
                        0.03 * s,
                        6,
                    );
                }
            }
            OtherKind::Cow => {
                let c = if t < 0.4 {
                    Vec3::splat(0.03)
                } else if t < 0.7 {
                    Vec3::new(0.3, 0.14, 0.06)
                } else {
                    Vec3::new(0.7, 0.68, 0.62)
                };
                let hide = paint(c, material::FUR);
                m.ellipsoid(
                    &hide,
                    w(Vec3::new(0.0, 0.0, 1.0)),
                    Vec3::new(0.95, 0.36, 0.42) * s,
                    rot,
                    16,
                );
                m.limb(
                    &hide,
                    w(Vec3::new(0.85, 0.0, 1.1)),
                    w(Vec3::new(1.15, 0.0, 1.0)),
                    0.2 * s,
                    10,
                );
                m.ellipsoid(
                    &hide,
                    w(Vec3::new(1.3, 0.0, 0.95)),
                    Vec3::new(0.25, 0.14, 0.16) * s,
                    rot,
                    10,
                );
                for (x, y) in [(0.6f32, 0.2f32), (0.6, -0.2), (-0.6, 0.2), (-0.6, -0.2)] {
                    m.limb(
                        &hide,
                        w(Vec3::new(x, y, 0.75)),
                        w(Vec3::new(x, y, 0.0)),
                        0.08 * s,
                        8,
                    );
                }
            }
            OtherKind::Person => {
                let cloth = paint(
                    [
                        Vec3::new(0.1, 0.12, 0.25),
                        Vec3::new(0.3, 0.05, 0.04),
                        Vec3::new(0.15, 0.2, 0.1),
                        Vec3::new(0.6, 0.55, 0.4),
                    ][((t * 3.99) as usize).min(3)],
                    material::PLAIN,
                );
                let skin = paint(Vec3::new(0.55, 0.38, 0.28), material::PLAIN);
                for y in [-0.1f32, 0.1] {
                    m.limb(
                        &cloth,
                        w(Vec3::new(0.0, y, 0.9)),
                        w(Vec3::new(0.0, y, 0.05)),
                        0.08 * s,
                        8,
                    );
                    m.limb(
                        &cloth,
                        w(Vec3::new(0.0, y * 2.3, 1.45)),
                        w(Vec3::new(0.05, y * 2.6, 0.85)),
                        0.05 * s,
                        6,
                    );
                }
                m.ellipsoid(
                    &cloth,
                    w(Vec3::new(0.0, 0.0, 1.22)),
                    Vec3::new(0.14, 0.22, 0.35) * s,
                    rot,
                    12,
                );
                m.ellipsoid(
                    &skin,
                    w(Vec3::new(0.0, 0.0, 1.68)),
                    Vec3::new(0.1, 0.09, 0.12) * s,
                    rot,
                    10,
                );
            }
            OtherKind::HayBale => {
                let straw = paint(
                    Vec3::new(0.45, 0.38, 0.2).lerp(Vec3::new(0.3, 0.28, 0.2), t),
                    material::FUR,
                );
                // A round bale lying on its side: an ellipsoid squashed
                // along its axis reads as a cylinder at a distance.
                m.ellipsoid(
                    &straw,
                    w(Vec3::new(0.0, 0.0, 0.75)),
                    Vec3::new(0.75, 0.62, 0.75) * s,
                    rot,
                    16,
                );
            }
            OtherKind::Stump => {
                let wood = paint(
                    Vec3::new(0.2, 0.14, 0.09).lerp(Vec3::new(0.3, 0.27, 0.22), t),
                    material::FUR,
                );
                m.cone(&wood, w(Vec3::ZERO), 0.3 * s, 0.22 * s, 0.5 * s, 10);
            }
            OtherKind::Trunk => {
                // Bark from dark brown to the grey of beech and birch.
                let bark = paint(
                    Vec3::new(0.09, 0.07, 0.05).lerp(Vec3::new(0.35, 0.34, 0.3), t * t),
                    material::FUR,
                );
                let r = 0.08 + 0.3 * t;
                m.cone(&bark, origin, r * s, r * 0.7 * s, 14.0 * s, 10);
            }
            OtherKind::Bush => {
                let leaf = paint(
                    [
                        Vec3::new(0.06, 0.16, 0.04),
                        Vec3::new(0.12, 0.2, 0.05),
                        Vec3::new(0.3, 0.18, 0.05),
                        Vec3::new(0.14, 0.1, 0.06),
                    ][((t * 3.99) as usize).min(3)],
                    material::FOLIAGE,
                );
                for k in 0..5 {
                    let a = k as f32 * 1.3 + t * 6.0;
                    let c = Vec3::new(a.cos() * 0.35, a.sin() * 0.35, 0.45 + 0.12 * (k % 3) as f32);
                    m.ellipsoid(&leaf, w(c), Vec3::new(0.45, 0.4, 0.38) * s, rot, 8);
                }
            }
            OtherKind::Log => {
                let bark = paint(
                    Vec3::new(0.16, 0.12, 0.08).lerp(Vec3::new(0.3, 0.28, 0.24), t),
                    material::FUR,
                );
                m.limb(
                    &bark,
                    w(Vec3::new(-1.4, 0.0, 0.16)),
                    w(Vec3::new(1.4, 0.0, 0.16)),
                    0.16 * s,
                    10,
                );
            }
            OtherKind::Grass => {
                let blade = paint(
                    Vec3::new(0.14, 0.22, 0.06).lerp(Vec3::new(0.38, 0.32, 0.16), t),
                    material::FOLIAGE,
                );
                // Blades leaning out of a clump, two triangles each.
                for k in 0..14 {
                    let a = k as f32 * 2.4;
                    let lean = Vec3::new(a.cos(), a.sin(), 0.0) * (0.1 + 0.02 * (k % 4) as f32);
                    let base = Vec3::new(a.cos(), a.sin(), 0.0) * 0.05;
                    let top = base + lean + Vec3::new(0.0, 0.0, 0.5 + 0.06 * (k % 5) as f32);
                    let side = Vec3::new(-a.sin(), a.cos(), 0.0) * 0.02;
                    m.tri(&blade, w(base - side), w(base + side), w(top));
                    m.tri(&blade, w(base + side), w(base - side), w(top));
                }
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_stands_on_the_ground_with_its_class() {
        for (k, kind) in OtherKind::ALL
            .into_iter()
            .chain(OtherKind::CLUTTER)
            .enumerate()
        {
            let o = Other {
                kind,
                position_m: [5.0, 5.0],
                heading_rad: 1.0,
                scale: 1.0,
                tint: k as f64 / 6.0,
            };
            let m = o.mesh(2);
            assert!(m.triangles() >= 20, "{kind:?}");
            let zmin = m
                .vertices
                .iter()
                .map(|v| v.pos[2])
                .fold(f32::INFINITY, f32::min);
            assert!((-0.05..0.1).contains(&zmin), "{kind:?} floor {zmin}");
            for v in &m.vertices {
                assert_eq!(Id(v.id).class(), Some(kind.class()), "{kind:?}");
            }
            let distractor = OtherKind::ALL.contains(&kind);
            assert_eq!(kind.class() == Class::Animal, distractor, "{kind:?}");
        }
    }
}
