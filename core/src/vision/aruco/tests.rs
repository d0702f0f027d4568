//! The detector on markers drawn here: a marker's cells warped into an
//! image through a known homography, supersampled in linear light (as a
//! camera's pixel integrates light, then encoded to sRGB), with a white quiet zone
//! on grey ground; the true corners are where the homography puts the
//! square's corners.

use super::*;

/// Draws marker `id` of `dict` with its outer corners at `corners`
/// (top-left first, clockwise in the image) into a `w` x `h` grey image.
fn draw(dict: Dictionary, id: usize, corners: [[f64; 2]; 4], w: usize, h: usize) -> Vec<u8> {
    let n = dict.bits();
    let cells = (n + 2) as f64;
    let code = dict.codes()[id];
    // Marker square [0, 1]^2 (cells of 1 / cells), quiet zone of one cell.
    let hm = pose::homography(&corners, &[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        .expect("homography");
    let shade = |x: f64, y: f64| -> f64 {
        let q = hm[6] * x + hm[7] * y + hm[8];
        let (u, v) = (
            (hm[0] * x + hm[1] * y + hm[2]) / q,
            (hm[3] * x + hm[4] * y + hm[5]) / q,
        );
        let c = 1.0 / cells;
        if !(-c..1.0 + c).contains(&u) || !(-c..1.0 + c).contains(&v) {
            return 110.0; // the pad
        }
        if !(0.0..1.0).contains(&u) || !(0.0..1.0).contains(&v) {
            return 230.0; // quiet zone
        }
        let (col, row) = ((u * cells) as usize, (v * cells) as usize);
        if row == 0 || col == 0 || row == n + 1 || col == n + 1 {
            return 15.0;
        }
        let bit = n * n - 1 - ((row - 1) * n + col - 1);
        if (code >> bit) & 1 == 1 { 230.0 } else { 15.0 }
    };
    let mut out = vec![0u8; w * h];
    let ss = 4;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for j in 0..ss {
                for i in 0..ss {
                    // Pixel centres at integers: pixel x covers [x - 0.5, x + 0.5).
                    let sx = x as f64 - 0.5 + (i as f64 + 0.5) / ss as f64;
                    let sy = y as f64 - 0.5 + (j as f64 + 0.5) / ss as f64;
                    acc += crate::vision::srgb::to_linear(shade(sx, sy) as u8);
                }
            }
            out[y * w + x] = crate::vision::srgb::from_linear(acc / (ss * ss) as f64);
        }
    }
    out
}

fn rotated(c: [[f64; 2]; 4], k: usize) -> [[f64; 2]; 4] {
    [c[k % 4], c[(k + 1) % 4], c[(k + 2) % 4], c[(k + 3) % 4]]
}

#[test]
fn every_dictionary_in_every_rotation_decodes_with_subpixel_corners() {
    let quad = [[101.3, 82.6], [212.8, 95.1], [201.4, 204.7], [90.2, 190.3]];
    for dict in Dictionary::ALL {
        for id in [0, 7, dict.len() - 1] {
            for k in 0..4 {
                // The marker's top-left at quad[k]: turned k quarters.
                let truth = rotated(quad, k);
                let img = draw(dict, id, truth, 320, 280);
                let g = GreyImage::new(320, 280, &img).expect("image");
                let found = detect(&g, dict, &Params::default());
                assert_eq!(found.len(), 1, "{dict:?} id {id} turn {k}: {found:?}");
                let d = found[0];
                assert_eq!(d.id as usize, id);
                assert_eq!(d.bit_errors, 0);
                for (c, t) in d.corners.iter().zip(&truth) {
                    let e = (c[0] - t[0]).hypot(c[1] - t[1]);
                    assert!(
                        e < 0.25,
                        "{dict:?} id {id} turn {k}: corner {c:?} vs {t:?} ({e:.3} px)"
                    );
                }
            }
        }
    }
}

#[test]
fn a_flipped_bit_is_corrected_and_noise_is_no_marker() {
    let quad = [[60.0, 50.0], [160.0, 50.0], [160.0, 150.0], [60.0, 150.0]];
    let dict = Dictionary::Dict6x6_250;
    let mut img = draw(dict, 42, quad, 220, 200);
    // Paint one inner cell the other colour (cell (2, 3) of 8: 12.5 px).
    let cell = 100.0 / 8.0;
    let (x0, y0) = (60.0 + 3.0 * cell, 50.0 + 2.0 * cell);
    let v = img[(y0 + cell / 2.0) as usize * 220 + (x0 + cell / 2.0) as usize];
    let flip = if v > 128 { 15 } else { 230 };
    for y in (y0 + 1.0) as usize..(y0 + cell - 1.0) as usize {
        for x in (x0 + 1.0) as usize..(x0 + cell - 1.0) as usize {
            img[y * 220 + x] = flip;
        }
    }
    let g = GreyImage::new(220, 200, &img).expect("image");
    let found = detect(&g, dict, &Params::default());
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!((found[0].id, found[0].bit_errors), (42, 1));

    // A pseudo-random texture holds no marker.
    let mut s = 12345u64;
    let noise: Vec<u8> = (0..200 * 200)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 56) as u8
        })
        .collect();
    let g = GreyImage::new(200, 200, &noise).expect("image");
    assert!(detect(&g, dict, &Params::default()).is_empty());
}

#[test]
fn the_pose_of_a_drawn_marker_is_where_it_was_drawn() {
    let cam = CameraMatrix::from_fov(400, 400, 60.0);
    let side = 0.16;
    // A marker 1.2 m ahead, tilted 25 degrees about x.
    let (a, t) = (25f64.to_radians(), [0.05, -0.03, 1.2]);
    let h = side / 2.0;
    let proj = |x: f64, y: f64| {
        let (py, pz) = (y * a.cos(), y * a.sin());
        let p = [x + t[0], -py + t[1], pz + t[2]];
        [cam.fx * p[0] / p[2] + cam.cx, cam.fy * p[1] / p[2] + cam.cy]
    };
    let corners = [proj(-h, h), proj(h, h), proj(h, -h), proj(-h, -h)];
    let img = draw(Dictionary::Dict4x4_50, 0, corners, 400, 400);
    let g = GreyImage::new(400, 400, &img).expect("image");
    let d = detect(&g, Dictionary::Dict4x4_50, &Params::default());
    assert_eq!(d.len(), 1);
    let p = estimate_pose(&d[0].corners, side, &cam).expect("pose");
    for k in 0..3 {
        assert!((p.translation[k] - t[k]).abs() < 0.005, "{p:?} vs {t:?}");
    }
}

#[test]
fn bad_images_are_refused_not_panicked_on() {
    assert!(GreyImage::new(10, 10, &[0; 99]).is_none());
    assert!(GreyImage::new(0, 10, &[]).is_none());
    let tiny = [200u8; 4];
    let g = GreyImage::new(2, 2, &tiny).expect("image");
    assert!(detect(&g, Dictionary::Dict4x4_50, &Params::default()).is_empty());
}
