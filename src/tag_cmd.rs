//! `guard tag`: finds the dock's ArUco tag in image files with the core's
//! detector (`guard_core::vision::aruco`), with its pose when the camera's
//! field of view is given; one JSON line an image on standard output.

use anyhow::{Result, bail};
use clap::Args;
use guard_adapters::onnx::RgbImage;
use guard_core::vision::aruco::{self, CameraMatrix, Dictionary, GreyImage, Params};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct TagArgs {
    /// Images (PNG or JPEG) or folders of them.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// ArUco dictionary: DICT_4X4_50, DICT_5X5_100 or DICT_6X6_250.
    #[arg(long, default_value = "DICT_4X4_50")]
    dict: String,
    /// Side of the tag's black square, metres (the pad's: 0.16).
    #[arg(long, default_value_t = 0.16)]
    side_m: f64,
    /// The camera's horizontal field of view, degrees (square pixels, centred
    /// principal point, no distortion): gives each tag's pose.
    #[arg(long)]
    hfov_deg: Option<f64>,
    /// Leave the corners where the contour put them (no subpixel refinement).
    #[arg(long)]
    no_refine: bool,
}

#[derive(Serialize)]
struct Pose {
    /// The tag's centre in the camera frame (x right, y down, z forward), m.
    translation_m: [f64; 3],
    /// Rotation from the tag's frame to the camera's, row-major.
    rotation: [[f64; 3]; 3],
    /// Distance from the camera to the tag's centre, m.
    distance_m: f64,
    /// Reprojection error of the corners, pixels (RMS).
    rms_px: f64,
}

#[derive(Serialize)]
struct Found {
    id: u32,
    corners_px: [[f64; 2]; 4],
    bit_errors: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pose: Option<Pose>,
}

#[derive(Serialize)]
struct ImageTags {
    image: String,
    width: u32,
    height: u32,
    tags: Vec<Found>,
}

/// Runs `guard tag`.
pub fn run(a: TagArgs) -> Result<()> {
    let dict = Dictionary::parse(&a.dict).map_err(|e| anyhow::anyhow!("--dict: {e}"))?;
    if !(a.side_m.is_finite() && a.side_m > 0.0) {
        bail!("--side-m {}: must be a positive number of metres", a.side_m);
    }
    if let Some(f) = a.hfov_deg
        && !(f > 0.0 && f < 180.0)
    {
        bail!("--hfov-deg {f}: must be in (0, 180)");
    }
    let params = Params {
        refine_corners: !a.no_refine,
        ..Params::default()
    };
    let files = crate::detect_cmd::image_files(&a.images)?;
    let (mut with_tag, total) = (0usize, files.len());
    for path in files {
        let img = RgbImage::read(&path)?;
        let g = aruco::grey_from_rgb(&img.data);
        let view = GreyImage::new(img.width as usize, img.height as usize, &g)
            .ok_or_else(|| anyhow::anyhow!("{}: empty image", path.display()))?;
        let cam = a
            .hfov_deg
            .map(|f| CameraMatrix::from_fov(img.width, img.height, f));
        let tags: Vec<Found> = aruco::detect(&view, dict, &params)
            .into_iter()
            .map(|d| Found {
                id: d.id,
                corners_px: d.corners,
                bit_errors: d.bit_errors,
                pose: cam
                    .and_then(|c| aruco::estimate_pose(&d.corners, a.side_m, &c))
                    .map(|p| Pose {
                        translation_m: p.translation,
                        rotation: p.rotation,
                        distance_m: p.translation.iter().map(|v| v * v).sum::<f64>().sqrt(),
                        rms_px: p.rms_px,
                    }),
            })
            .collect();
        if !tags.is_empty() {
            with_tag += 1;
        }
        let line = ImageTags {
            image: path.display().to_string(),
            width: img.width,
            height: img.height,
            tags,
        };
        println!("{}", serde_json::to_string(&line)?);
    }
    eprintln!("{total} image(s), {with_tag} with a {} tag", dict.name());
    Ok(())
}
