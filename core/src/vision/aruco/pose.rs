//! The marker's pose in the camera frame (OpenCV's: x right, y down, z
//! forward) from its four corners: the plane-to-image homography,
//! decomposed into a rotation and a translation, then refined by
//! Gauss-Newton on the corners' reprojection error. Also the homography
//! itself, which reading the cells uses.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// A pinhole camera without distortion, pixels (OpenCV's convention: pixel
/// centres at integers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraMatrix {
    /// Focal lengths.
    pub fx: f64,
    /// Vertical focal length.
    pub fy: f64,
    /// Principal point.
    pub cx: f64,
    /// Principal point, vertical.
    pub cy: f64,
}

impl CameraMatrix {
    /// A centred camera of `width` x `height` pixels and a horizontal field
    /// of view in degrees, square pixels (how GUARD's renderer draws).
    pub fn from_fov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let f = f64::from(width) / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        CameraMatrix {
            fx: f,
            fy: f,
            cx: f64::from(width) / 2.0 - 0.5,
            cy: f64::from(height) / 2.0 - 0.5,
        }
    }

    fn project(&self, p: &Vector3<f64>) -> [f64; 2] {
        [self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy]
    }
}

/// Where the marker is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MarkerPose {
    /// Rotation from the marker's frame (x right, y up along its top edge,
    /// z out of its face: OpenCV's) to the camera's, row-major.
    pub rotation: [[f64; 3]; 3],
    /// The marker's centre in the camera frame, metres.
    pub translation: [f64; 3],
    /// Root-mean-square reprojection error of the corners, pixels.
    pub rms_px: f64,
}

/// The homography mapping each `src` point to its `dst` point (four or
/// more), row-major with `h[8] = 1`; `None` when the points are degenerate.
pub fn homography(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<[f64; 9]> {
    if src.len() != dst.len() || src.len() < 4 {
        return None;
    }
    // Normal equations of the 2n x 8 system, h33 fixed at 1.
    let mut ata = SMatrix::<f64, 8, 8>::zeros();
    let mut atb = SVector::<f64, 8>::zeros();
    for (s, d) in src.iter().zip(dst) {
        let (x, y, u, v) = (s[0], s[1], d[0], d[1]);
        let rows = [
            ([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y], u),
            ([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y], v),
        ];
        for (r, b) in rows {
            let r = SVector::<f64, 8>::from_row_slice(&r);
            ata += r * r.transpose();
            atb += r * b;
        }
    }
    let h = ata.lu().solve(&atb)?;
    if h.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0])
}

/// The pose moved by `d`: a small rotation `d[0..3]` (a rotation vector)
/// applied after `r`, and `d[3..6]` added to `t`.
fn perturbed(
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    d: &SVector<f64, 6>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let w = Vector3::new(d[0], d[1], d[2]);
    let dr = nalgebra::Rotation3::new(w).into_inner();
    (dr * r, t + Vector3::new(d[3], d[4], d[5]))
}

/// The pose of a square marker of side `side_m` from its corners (the
/// marker's top-left first, clockwise in the image, as `detect` gives
/// them); `None` when the corners are degenerate.
pub fn estimate_pose(
    corners: &[[f64; 2]; 4],
    side_m: f64,
    cam: &CameraMatrix,
) -> Option<MarkerPose> {
    let h = side_m / 2.0;
    // OpenCV's object points for a marker: top-left, top-right,
    // bottom-right, bottom-left, y up.
    let obj = [[-h, h], [h, h], [h, -h], [-h, -h]];
    let norm: Vec<[f64; 2]> = corners
        .iter()
        .map(|c| [(c[0] - cam.cx) / cam.fx, (c[1] - cam.cy) / cam.fy])
        .collect();
    let hm = homography(&obj, &norm)?;
    let hm = Matrix3::from_row_slice(&hm);
    let (h1, h2, h3) = (
        hm.column(0).into_owned(),
        hm.column(1).into_owned(),
        hm.column(2).into_owned(),
    );
    let mut lambda = 2.0 / (h1.norm() + h2.norm());
    if h3.z * lambda < 0.0 {
        lambda = -lambda; // the marker is in front of the camera
    }
    let (r1, r2) = (h1 * lambda, h2 * lambda);
    let r3 = r1.cross(&r2);
    let approx = Matrix3::from_columns(&[r1, r2, r3]);
    // Nearest rotation.
    let svd = approx.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    let mut rot = r;
    let mut t = h3 * lambda;
    // Gauss-Newton on the eight reprojection residuals, each step a small
    // rotation applied to the current one (a global rotation vector is
    // singular at half a turn, which is how a camera looking down sees a
    // tag facing up).
    let obj3: Vec<Vector3<f64>> = obj.iter().map(|o| Vector3::new(o[0], o[1], 0.0)).collect();
    let residuals = |r: &Matrix3<f64>, t: &Vector3<f64>| -> Option<SVector<f64, 8>> {
        let mut out = SVector::<f64, 8>::zeros();
        for (i, o) in obj3.iter().enumerate() {
            let p = r * o + t;
            if p.z <= 1e-9 {
                return None;
            }
            let q = cam.project(&p);
            out[2 * i] = q[0] - corners[i][0];
            out[2 * i + 1] = q[1] - corners[i][1];
        }
        Some(out)
    };
    let mut res = residuals(&rot, &t)?;
    for _ in 0..30 {
        let mut jac = SMatrix::<f64, 8, 6>::zeros();
        for k in 0..6 {
            let eps = 1e-7;
            let mut d = SVector::<f64, 6>::zeros();
            d[k] = eps;
            let (r2, t2) = perturbed(&rot, &t, &d);
            let res2 = residuals(&r2, &t2)?;
            jac.set_column(k, &((res2 - res) / eps));
        }
        let jtj = jac.transpose() * jac;
        let step = (jtj + SMatrix::<f64, 6, 6>::identity() * 1e-12)
            .lu()
            .solve(&(jac.transpose() * res))?;
        let (r2, t2) = perturbed(&rot, &t, &(-step));
        match residuals(&r2, &t2) {
            Some(res2) if res2.norm() <= res.norm() => {
                rot = r2;
                t = t2;
                res = res2;
                if step.norm() < 1e-12 {
                    break;
                }
            }
            _ => break,
        }
    }
    let r = rot;
    Some(MarkerPose {
        rotation: [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ],
        translation: [t.x, t.y, t.z],
        rms_px: (res.norm_squared() / 4.0).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_projected_marker_gives_its_pose_back() {
        let cam = CameraMatrix::from_fov(640, 480, 70.0);
        let r = nalgebra::Rotation3::from_euler_angles(2.9, 0.2, 0.4).into_inner();
        let t = Vector3::new(0.1, -0.05, 2.0);
        let h = 0.08;
        let obj = [[-h, h], [h, h], [h, -h], [-h, -h]];
        let corners: Vec<[f64; 2]> = obj
            .iter()
            .map(|o| cam.project(&(r * Vector3::new(o[0], o[1], 0.0) + t)))
            .collect();
        let c = [corners[0], corners[1], corners[2], corners[3]];
        let p = estimate_pose(&c, 0.16, &cam).expect("pose");
        for k in 0..3 {
            assert!((p.translation[k] - t[k]).abs() < 1e-6, "{p:?}");
        }
        let got = Matrix3::from_row_slice(&p.rotation.concat());
        assert!((got - r).norm() < 1e-6, "{got} vs {r}");
        assert!(p.rms_px < 1e-6);
    }

    #[test]
    fn a_homography_maps_its_points() {
        let src = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let dst = [[10.0, 10.0], [30.0, 12.0], [28.0, 35.0], [9.0, 30.0]];
        let h = homography(&src, &dst).expect("h");
        for (s, d) in src.iter().zip(&dst) {
            let w = h[6] * s[0] + h[7] * s[1] + h[8];
            let x = (h[0] * s[0] + h[1] * s[1] + h[2]) / w;
            let y = (h[3] * s[0] + h[4] * s[1] + h[5]) / w;
            assert!((x - d[0]).abs() < 1e-9 && (y - d[1]).abs() < 1e-9);
        }
    }
}
