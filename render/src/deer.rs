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
    /// Nose-to-tail length of this deer, metres.
    pub fn length_m(&self) -> f64 {
        1.8 * self.scale
    }

    /// Height of the highest point in its pose, metres.
    pub fn height_m(&self) -> f64 {
        let h = match self.pose {
            DeerPose::Standing | DeerPose::Walking => 1.45,
            DeerPose::Running => 1.25,
            DeerPose::Grazing => 1.02,
            DeerPose::Lying => 0.96,
        };
        h * self.scale
    }

    /// The mesh of deer number `index` (its instance id is `index + 1`).
    pub fn mesh(&self, index: u32) -> Mesh {
        let id = Id::new(Class::Deer, index + 1);
        let summer = Vec3::new(0.30, 0.12, 0.045);
        let winter = Vec3::new(0.18, 0.13, 0.09);
        let coat = summer.lerp(winter, self.coat.clamp(0.0, 1.0) as f32) * self.shade as f32;
        let body = Paint {
            color: coat,
            id,
            material: material::FUR,
        };
        let dark = Paint {
            color: coat * 0.6,
            ..body
        };
        let white = Paint {
            color: Vec3::new(0.75, 0.72, 0.66),
            ..body
        };
        let nose = Paint {
            color: Vec3::splat(0.03),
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
        m.ellipsoid(
            &body,
            w(Vec3::new(0.0, 0.0, body_z)),
            Vec3::new(0.58, 0.2, 0.23) * s,
            rot,
            16,
        );
        m.ellipsoid(
            &white,
            w(Vec3::new(0.02, 0.0, body_z - 0.1)),
            Vec3::new(0.44, 0.15, 0.14) * s,
            rot,
            12,
        );
        // Neck and head.
        let (neck_a, neck_b, head, head_tilt) = match self.pose {
            DeerPose::Grazing => (
                Vec3::new(0.45, 0.0, body_z + 0.02),
                Vec3::new(0.72, 0.0, 0.3),
                Vec3::new(0.8, 0.0, 0.13),
                1.2,
            ),
            DeerPose::Running => (
                Vec3::new(0.45, 0.0, body_z + 0.08),
                Vec3::new(0.75, 0.0, body_z + 0.3),
                Vec3::new(0.9, 0.0, body_z + 0.35),
                0.1,
            ),
            DeerPose::Lying => (
                Vec3::new(0.4, 0.0, body_z + 0.08),
                Vec3::new(0.55, 0.0, body_z + 0.42),
                Vec3::new(0.66, 0.0, body_z + 0.48),
                0.35,
            ),
            DeerPose::Standing | DeerPose::Walking => (
                Vec3::new(0.45, 0.0, body_z + 0.08),
                Vec3::new(0.62, 0.0, body_z + 0.42),
                Vec3::new(0.72, 0.0, body_z + 0.48),
                0.35,
            ),
        };
        m.limb(&body, w(neck_a), w(neck_b), 0.09 * s, 10);
        m.ellipsoid(
            &body,
            w(head),
            Vec3::new(0.16, 0.07, 0.08) * s,
            rot * pitch(head_tilt),
            10,
        );
        let fwd = pitch(head_tilt) * Vec3::X;
        m.ellipsoid(&nose, w(head + fwd * 0.15), Vec3::splat(0.03) * s, rot, 6);
        for side in [-1.0f32, 1.0] {
            let base = head + Vec3::new(-0.08, side * 0.05, 0.06);
            m.limb(
                &dark,
                w(base),
                w(base + Vec3::new(-0.05, side * 0.1, 0.1)),
                0.035 * s,
                6,
            );
        }
        // Tail: white flag raised when running.
        let tail = Vec3::new(-0.6, 0.0, body_z + 0.1);
        let tail_tip = if running {
            tail + Vec3::new(-0.05, 0.0, 0.22)
        } else {
            tail + Vec3::new(-0.08, 0.0, -0.16)
        };
        m.limb(
            if running { &white } else { &body },
            w(tail),
            w(tail_tip),
            0.05 * s,
            8,
        );
        // Legs: hips and shoulders to hooves, swung by the stride.
        let swing = match self.pose {
            DeerPose::Walking => 0.3,
            DeerPose::Running => 0.7,
            _ => 0.0,
        };
        let phase = self.stride as f32 * std::f32::consts::TAU;
        for (k, (x, y)) in [
            (0.38f32, 0.11f32),
            (0.38, -0.11),
            (-0.4, 0.11),
            (-0.4, -0.11),
        ]
        .into_iter()
        .enumerate()
        {
            let top = Vec3::new(x, y, body_z - 0.08);
            if lying {
                let fold = Vec3::new(x + if x > 0.0 { 0.25 } else { -0.05 }, y * 1.6, 0.08);
                m.limb(&dark, w(top), w(fold), 0.045 * s, 8);
                continue;
            }
            let offset = [0.0, 0.5, 0.5, 0.0][k];
            let a = swing * (phase + offset * std::f32::consts::TAU).sin();
            let len = body_z - 0.08;
            let foot = top + Vec3::new(a.sin() * len, 0.0, -a.cos() * len);
            let knee =
                top.lerp(foot, 0.5) + Vec3::new(if x > 0.0 { 0.03 } else { -0.04 }, 0.0, 0.0);
            m.limb(&body, w(top), w(knee), 0.055 * s, 8);
            m.limb(&dark, w(knee), w(foot), 0.032 * s, 8);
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
