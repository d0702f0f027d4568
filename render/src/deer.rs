//! Procedural white-tailed deer: a body, belly, neck, head, ears, tail and
//! four legs built from ellipsoids, varied in size, coat and pose
//! (standing, grazing head down, walking, running with the tail up, lying).
//!
//! Proportions are an adult doe's (shoulder about 0.9 m, nose to tail about
//! 1.8 m) times `scale`. This module builds meshes; it does not decide where
//! deer are (the dataset and the twin do).

use crate::mesh::{Class, Id, Mesh, Paint, material};
use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// What a deer is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeerPose {
    /// Standing, head up, alert.
    Standing,
    /// Grazing, head down at the ground.
    Grazing,
    /// Walking.
    Walking,
    /// Running, the white tail raised.
    Running,
    /// Lying down, legs folded.
    Lying,
}

impl DeerPose {
    /// Every pose.
    pub const ALL: [DeerPose; 5] = [
        DeerPose::Standing,
        DeerPose::Grazing,
        DeerPose::Walking,
        DeerPose::Running,
        DeerPose::Lying,
    ];
}

/// One deer in a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Deer {
    /// Ground point under the middle of the body, local metres.
    pub position_m: [f64; 2],
    /// Heading, radians counter-clockwise from east.
    pub heading_rad: f64,
    /// Pose.
    pub pose: DeerPose,
    /// Size relative to an adult doe (fawn about 0.6, buck about 1.15).
    pub scale: f64,
    /// Coat: 0 the red-brown summer coat, 1 the grey-brown winter coat.
    pub coat: f64,
    /// Brightness of the coat, 0.8..1.2.
    pub shade: f64,
    /// Phase of the stride, 0..1 (walking and running).
    pub stride: f64,
}

impl Deer {
    /// An adult doe in her summer coat at `position_m`, heading
    /// `heading_rad`: running when `fleeing`, walking when `moving`, else
    /// grazing (how a replay draws the twin's deer, which carry no more).
    pub fn doe(position_m: [f64; 2], heading_rad: f64, moving: bool, fleeing: bool) -> Deer {
        Deer {
            position_m,
            heading_rad,
            pose: if fleeing {
                DeerPose::Running
            } else if moving {
                DeerPose::Walking
            } else {
                DeerPose::Grazing
            },
            scale: 1.0,
            coat: 0.3,
            shade: 1.0,
            stride: 0.3,
        }
    }

    /// Nose-to-tail length of this deer, metres.
    pub fn length_m(&self) -> f64 {
        1.8 * self.scale
    }

    /// Whether this deer is a buck with antlers: an adult of scale 1.05
    /// and more (bucks are the larger deer of a herd).
    pub fn has_antlers(&self) -> bool {
        self.scale >= 1.05
    }

    /// Height of the highest point in its pose, metres (antlers included).
    pub fn height_m(&self) -> f64 {
        let h = match self.pose {
            DeerPose::Standing | DeerPose::Walking => 1.45,
            DeerPose::Running => 1.26,
            DeerPose::Grazing => 1.02,
            DeerPose::Lying => 0.98,
        };
        // Antlers top a buck whose head is up; grazing or lying, the back
        // or the ears stay the highest point.
        let h = match (self.has_antlers(), self.pose) {
            (true, DeerPose::Standing | DeerPose::Walking) => 1.66,
            (true, DeerPose::Running) => 1.52,
            _ => h,
        };
        h * self.scale
    }

    /// The mesh of deer number `index` (its instance id is `index + 1`).
    ///
    /// A white-tailed deer's build and coat: a deep chest and rounded
    /// haunches on slender legs, a darker back shading to a white belly,
    /// the white throat patch, muzzle band and rump, a tail white beneath
    /// (raised as a flag when running), large ears, eyes that shine under
    /// an infrared illuminator, and antlers on bucks.
    pub fn mesh(&self, index: u32) -> Mesh {
        let id = Id::new(Class::Deer, index + 1);
        let summer = Vec3::new(0.32, 0.16, 0.075);
        let winter = Vec3::new(0.2, 0.16, 0.12);
        let coat = summer.lerp(winter, self.coat.clamp(0.0, 1.0) as f32) * self.shade as f32;
        let body = Paint {
            color: coat,
            id,
            material: material::FUR,
        };
        let back = Paint {
            color: coat * 0.72,
            ..body
        };
        let dark = Paint {
            color: coat * 0.55,
            ..body
        };
        let pale = Paint {
            color: coat.lerp(Vec3::new(0.55, 0.5, 0.44), 0.5),
            ..body
        };
        let white = Paint {
            color: Vec3::new(0.78, 0.75, 0.7),
            ..body
        };
        let black = Paint {
            color: Vec3::splat(0.025),
            ..body
        };
        let eye = Paint {
            color: Vec3::splat(0.02),
            material: material::EYE,
            ..body
        };
        let antler = Paint {
            color: Vec3::new(0.42, 0.35, 0.25),
            material: material::PLAIN,
            ..body
        };
        let s = self.scale as f32;
        let (sh, ch) = (self.heading_rad as f32).sin_cos();
        let rot = Mat3::from_cols(Vec3::new(ch, sh, 0.0), Vec3::new(-sh, ch, 0.0), Vec3::Z);
        let origin = Vec3::new(self.position_m[0] as f32, self.position_m[1] as f32, 0.0);
        // Local frame: x forward, y left, z up; metres for a doe.
        let w = |p: Vec3| origin + rot * (p * s);
        let mut m = Mesh::new();
        let lying = self.pose == DeerPose::Lying;
        let running = self.pose == DeerPose::Running;
        let body_z = if lying {
            0.3
        } else if running {
            0.72
        } else {
            0.78
        };
        let pitch = |a: f32| Mat3::from_rotation_y(a);
        let blob = |m: &mut Mesh, p: &Paint, c: Vec3, r: Vec3, seg: u32| {
            m.ellipsoid(p, w(c), r * s, rot, seg);
        };
        // Trunk: barrel, deep chest, rounded haunch, the darker saddle and
        // the white belly and rump.
        blob(
            &mut m,
            &body,
            Vec3::new(0.0, 0.0, body_z),
            Vec3::new(0.5, 0.17, 0.2),
            18,
        );
        blob(
            &mut m,
            &body,
            Vec3::new(0.27, 0.0, body_z - 0.01),
            Vec3::new(0.25, 0.175, 0.23),
            14,
        );
        blob(
            &mut m,
            &body,
            Vec3::new(-0.3, 0.0, body_z + 0.01),
            Vec3::new(0.25, 0.18, 0.21),
            14,
        );
        blob(
            &mut m,
            &back,
            Vec3::new(-0.02, 0.0, body_z + 0.09),
            Vec3::new(0.48, 0.125, 0.125),
            14,
        );
        blob(
            &mut m,
            &white,
            Vec3::new(0.02, 0.0, body_z - 0.11),
            Vec3::new(0.4, 0.135, 0.11),
            12,
        );
        blob(
            &mut m,
            &white,
            Vec3::new(-0.47, 0.0, body_z - 0.02),
            Vec3::new(0.08, 0.12, 0.13),
            10,
        );
        // Neck and head.
        let (neck_a, neck_b, head, head_tilt) = match self.pose {
            DeerPose::Grazing => (
                Vec3::new(0.42, 0.0, body_z + 0.02),
                Vec3::new(0.72, 0.0, 0.3),
                Vec3::new(0.8, 0.0, 0.13),
                1.2,
            ),
            DeerPose::Running => (
                Vec3::new(0.42, 0.0, body_z + 0.08),
                Vec3::new(0.75, 0.0, body_z + 0.3),
                Vec3::new(0.88, 0.0, body_z + 0.35),
                0.1,
            ),
            DeerPose::Lying => (
                Vec3::new(0.38, 0.0, body_z + 0.08),
                Vec3::new(0.55, 0.0, body_z + 0.42),
                Vec3::new(0.64, 0.0, body_z + 0.48),
                0.35,
            ),
            DeerPose::Standing | DeerPose::Walking => (
                Vec3::new(0.4, 0.0, body_z + 0.06),
                Vec3::new(0.64, 0.0, body_z + 0.37),
                Vec3::new(0.75, 0.0, body_z + 0.43),
                0.45,
            ),
        };
        // The neck thickens towards the shoulders.
        let neck_mid = neck_a.lerp(neck_b, 0.45);
        m.limb(&body, w(neck_a), w(neck_mid), 0.12 * s, 12);
        m.limb(&body, w(neck_mid), w(neck_b), 0.085 * s, 12);
        let throat =
            neck_b.lerp(neck_a, 0.25) + (neck_b - neck_a).cross(Vec3::Y).normalize() * 0.05;
        blob(&mut m, &white, throat, Vec3::new(0.05, 0.055, 0.05), 8);
        let tilt = rot * pitch(head_tilt);
        m.ellipsoid(&body, w(head), Vec3::new(0.13, 0.072, 0.085) * s, tilt, 12);
        let fwd = pitch(head_tilt) * Vec3::X;
        let down = pitch(head_tilt) * -Vec3::Z;
        let muzzle = head + fwd * 0.12 + down * 0.015;
        m.ellipsoid(
            &pale,
            w(muzzle),
            Vec3::new(0.085, 0.05, 0.052) * s,
            tilt,
            10,
        );
        m.ellipsoid(
            &white,
            w(muzzle - fwd * 0.035),
            Vec3::new(0.03, 0.053, 0.05) * s,
            tilt,
            8,
        );
        m.ellipsoid(
            &black,
            w(muzzle + fwd * 0.075),
            Vec3::new(0.022, 0.032, 0.026) * s,
            tilt,
            6,
        );
        for side in [-1.0f32, 1.0] {
            let e = head + fwd * 0.04 + Vec3::new(0.0, side * 0.058, 0.0) - down * 0.025;
            blob(&mut m, &eye, e, Vec3::splat(0.016), 6);
            // Ears: large, cupped, turned out to the side.
            let base = head - fwd * 0.06 + Vec3::new(0.0, side * 0.045, 0.0) - down * 0.06;
            let dir = Vec3::new(-0.25, side * 0.8, 0.75).normalize();
            let ear_rot = {
                let z = dir;
                let x = Vec3::X.cross(z).normalize_or_zero();
                let x = if x == Vec3::ZERO { Vec3::Y } else { x };
                Mat3::from_cols(x, z.cross(x), z)
            };
            m.ellipsoid(
                &dark,
                w(base + dir * 0.08),
                Vec3::new(0.055, 0.02, 0.085) * s,
                rot * ear_rot,
                8,
            );
            m.ellipsoid(
                &white,
                w(base + dir * 0.075 + Vec3::new(0.01, 0.0, 0.0)),
                Vec3::new(0.035, 0.012, 0.06) * s,
                rot * ear_rot,
                6,
            );
            if self.has_antlers() && !lying {
                // Main beam up, out and forward, with tines off its top.
                let root = head - fwd * 0.04 + Vec3::new(0.0, side * 0.035, 0.0) - down * 0.08;
                let p1 = root + Vec3::new(-0.05, side * 0.12, 0.14);
                let p2 = p1 + Vec3::new(0.1, side * 0.06, 0.1);
                let p3 = p2 + Vec3::new(0.14, -side * 0.05, 0.02);
                for (a, b, r) in [(root, p1, 0.02), (p1, p2, 0.017), (p2, p3, 0.013)] {
                    m.limb(&antler, w(a), w(b), r * s, 6);
                }
                for t in [p1.lerp(p2, 0.3), p2, p2.lerp(p3, 0.6)] {
                    m.limb(&antler, w(t), w(t + Vec3::new(0.01, 0.0, 0.1)), 0.01 * s, 5);
                }
            }
        }
        // Tail: brown on top, white beneath; raised as a white flag when
        // running.
        let tail = Vec3::new(-0.55, 0.0, body_z + 0.1);
        if running {
            let tip = tail + Vec3::new(-0.06, 0.0, 0.24);
            m.limb(&white, w(tail), w(tip), 0.07 * s, 10);
            m.limb(
                &body,
                w(tail + Vec3::new(0.02, 0.0, 0.02)),
                w(tip + Vec3::new(0.02, 0.0, 0.0)),
                0.035 * s,
                8,
            );
        } else {
            let tip = tail + Vec3::new(-0.07, 0.0, -0.17);
            m.limb(&white, w(tail), w(tip), 0.05 * s, 8);
            m.limb(
                &body,
                w(tail + Vec3::new(-0.02, 0.0, 0.0)),
                w(tip + Vec3::new(-0.02, 0.0, 0.0)),
                0.04 * s,
                8,
            );
        }
        // Legs: thick upper legs from shoulder and hip, slender cannons,
        // dark hooves; swung by the stride.
        let swing = match self.pose {
            DeerPose::Walking => 0.3,
            DeerPose::Running => 0.7,
            _ => 0.0,
        };
        let phase = self.stride as f32 * std::f32::consts::TAU;
        for (k, (x, y)) in [(0.34f32, 0.1f32), (0.34, -0.1), (-0.36, 0.1), (-0.36, -0.1)]
            .into_iter()
            .enumerate()
        {
            let hind = x < 0.0;
            let top = Vec3::new(x, y, body_z - 0.08);
            if lying {
                let fold = Vec3::new(x + if hind { -0.05 } else { 0.25 }, y * 1.6, 0.08);
                m.limb(&dark, w(top), w(fold), 0.05 * s, 8);
                continue;
            }
            let offset = [0.0, 0.5, 0.5, 0.0][k];
            let a = swing * (phase + offset * std::f32::consts::TAU).sin();
            let len = body_z - 0.08;
            let foot = top + Vec3::new(a.sin() * len, 0.0, -a.cos() * len);
            let knee = top.lerp(foot, 0.45) + Vec3::new(if hind { -0.06 } else { 0.03 }, 0.0, 0.0);
            m.limb(
                &body,
                w(top),
                w(knee),
                if hind { 0.075 } else { 0.065 } * s,
                10,
            );
            m.limb(&pale, w(knee), w(foot), 0.028 * s, 8);
            m.ellipsoid(
                &black,
                w(foot + Vec3::new(0.015, 0.0, 0.02)),
                Vec3::new(0.035, 0.025, 0.025) * s,
                rot,
                6,
            );
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deer(pose: DeerPose) -> Deer {
        Deer {
            position_m: [10.0, -4.0],
            heading_rad: 0.7,
            pose,
            scale: 1.0,
            coat: 0.3,
            shade: 1.0,
            stride: 0.25,
        }
    }

    #[test]
    fn a_buck_wears_antlers_and_its_height_counts_them() {
        for pose in DeerPose::ALL {
            let buck = Deer {
                scale: 1.1,
                ..deer(pose)
            };
            assert!(buck.has_antlers() && !deer(pose).has_antlers());
            let top = buck
                .mesh(0)
                .vertices
                .iter()
                .map(|v| f64::from(v.pos[2]))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                top <= buck.height_m() + 1e-6 && top >= buck.height_m() - 0.08,
                "{pose:?}: top {top}, height {}",
                buck.height_m()
            );
        }
    }

    #[test]
    fn every_pose_stands_on_the_ground_within_its_size() {
        for pose in DeerPose::ALL {
            let d = deer(pose);
            let m = d.mesh(3);
            assert!(m.triangles() > 500, "{pose:?}");
            let (mut zmin, mut zmax, mut rmax) = (f32::INFINITY, f32::NEG_INFINITY, 0.0f32);
            for v in &m.vertices {
                zmin = zmin.min(v.pos[2]);
                zmax = zmax.max(v.pos[2]);
                let r = ((v.pos[0] - 10.0).powi(2) + (v.pos[1] + 4.0).powi(2)).sqrt();
                rmax = rmax.max(r);
                assert_eq!(Id(v.id).instance(), 4);
            }
            // A galloping deer may have every hoof off the ground.
            let lift = if pose == DeerPose::Running { 0.25 } else { 0.1 };
            assert!(zmin > -0.1 && zmin < lift, "{pose:?} floor {zmin}");
            assert!(f64::from(zmax) <= d.height_m(), "{pose:?} top {zmax}");
            assert!(
                f64::from(zmax) >= d.height_m() - 0.05,
                "{pose:?} top {zmax}"
            );
            assert!(
                f64::from(rmax) <= d.length_m() / 2.0 + 0.2,
                "{pose:?} reach {rmax}"
            );
        }
    }
}
