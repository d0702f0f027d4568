//! Labelled datasets for training and evaluating the detector: camera poses
//! drawn like a patrolling drone's, deer placed like the twin's herds, and
//! the files Ultralytics and COCO tools read.
//!
//! Layout of a dataset folder:
//! `images/{train,val}/NAME.png`, `labels/{train,val}/NAME.txt` (YOLO: class
//! cx cy w h, normalised; only deer that count), `data.yaml`,
//! `annotations.json` (COCO, every deer in view, with `ignore` and
//! `iscrowd` set for those too small or hidden, and the light and camera
//! of each image), and `contact_sheet.png`.
//!
//! Everything is drawn from the seed: image `i` uses its own stream, so the
//! same seed gives the same dataset.

use crate::aruco::Marker;
use crate::deer::{Deer, DeerPose};
use crate::frame::{Frame, write_png};
use crate::light::{Light, LightKind};
use crate::scene::Style;
use crate::{RenderError, Renderer};
use glam::DVec2;
use guard_core::camera::{Camera, CameraPose};
use guard_core::farm::{Farm, ObstacleKind};
use guard_core::rng::Rand;
use serde::Serialize;
use std::path::Path;

/// Images rendered with one farm look before the look changes.
pub const STYLE_EVERY: usize = 100;

/// What to render.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Images.
    pub n: usize,
    /// Seed.
    pub seed: u64,
    /// Lights to draw from.
    pub lights: Vec<LightKind>,
    /// Every `val_every`-th image goes to the validation split (0: none).
    pub val_every: usize,
    /// Patrol altitude range, metres above ground.
    pub altitude_m: [f64; 2],
    /// Gimbal pitch range, degrees (negative looks down).
    pub pitch_deg: [f64; 2],
    /// The dock marker.
    pub marker: Marker,
}

impl Spec {
    /// `n` images from `seed` in `lights`, with the patrol's defaults:
    /// 10-30 m up (the planner flies at 15 m), the gimbal 40-90 degrees
    /// down (the mission's default is 60), every tenth image for validation.
    pub fn new(n: usize, seed: u64, lights: Vec<LightKind>) -> Spec {
        Spec {
            n,
            seed,
            lights,
            val_every: 10,
            altitude_m: [10.0, 30.0],
            pitch_deg: [-90.0, -40.0],
            marker: Marker::default(),
        }
    }
}

/// One image's description, drawn from the seed.
#[derive(Debug, Clone, Serialize)]
pub struct Shot {
    /// Camera pose.
    pub pose: CameraPose,
    /// Light.
    pub light: Light,
    /// Deer in the scene.
    pub deer: Vec<Deer>,
    /// Farm look seed.
    pub style: Style,
}

/// A uniform point inside the farm boundary.
fn point_in_farm(farm: &Farm, r: &mut Rand) -> DVec2 {
    let (lo, hi) = farm.boundary.bounds();
    for _ in 0..1000 {
        let p = DVec2::new(r.range(lo.x, hi.x), r.range(lo.y, hi.y));
        if farm.boundary.contains(p) {
            return p;
        }
    }
    farm.stations[0].position
}

/// The look of block `block` of a dataset.
pub fn style_for(seed: u64, block: usize, marker: Marker) -> Style {
    let mut r = Rand::new(seed, 0x5354_0000 + block as u64);
    let lo = r.range(0.1, 0.4);
    Style {
        seed: seed.wrapping_mul(1_000_003).wrapping_add(block as u64),
        crop_share: r.range(0.3, 0.8),
        crop_height_m: [lo, r.range(lo + 0.2, 1.6)],
        marker,
    }
}

fn draw_light(kind: LightKind, r: &mut Rand, index: usize) -> Light {
    let mut l = Light::nominal(kind);
    match kind {
        LightKind::Day => {
            l.sun_azimuth_deg = r.range(0.0, 360.0);
            l.sun_elevation_deg = r.range(25.0, 70.0);
            l.exposure = r.range(0.8, 1.2);
            l.noise_sigma = if r.chance(0.3) {
                r.range(0.0, 0.02)
            } else {
                0.0
            };
        }
        LightKind::Dusk => {
            l.sun_azimuth_deg = r.range(240.0, 300.0);
            l.sun_elevation_deg = r.range(1.0, 8.0);
            l.exposure = r.range(0.7, 1.4);
            l.noise_sigma = r.range(0.005, 0.03);
        }
        LightKind::Night => {
            l.exposure = r.range(0.6, 1.5);
            l.noise_sigma = r.range(0.01, 0.05);
        }
    }
    if r.chance(0.3) {
        l.haze_per_m = r.range(0.002, 0.015);
    }
    l.noise_seed = index as u32;
    l
}

/// Herd sizes as the twin draws them (1 to 7, mostly small).
fn herd_size(r: &mut Rand) -> usize {
    let u = r.uniform();
    let cdf = [0.25, 0.5, 0.7, 0.82, 0.9, 0.96, 1.0];
    cdf.iter().position(|c| u < *c).unwrap_or(6) + 1
}

fn draw_pose(r: &mut Rand) -> DeerPose {
    let u = r.uniform();
    match u {
        u if u < 0.25 => DeerPose::Standing,
        u if u < 0.6 => DeerPose::Grazing,
        u if u < 0.8 => DeerPose::Walking,
        u if u < 0.9 => DeerPose::Running,
        _ => DeerPose::Lying,
    }
}

/// Whether a deer may stand at `p` (not inside a building or on the dock;
/// under a tree is fine, and half hidden there).
fn standable(farm: &Farm, p: DVec2) -> bool {
    !farm
        .obstacles
        .iter()
        .any(|o| o.kind != ObstacleKind::Tree && o.footprint.contains(p))
        && farm.stations.iter().all(|s| s.position.distance(p) > 1.5)
}

/// A herd in view of `cam`, like the twin's: grazing in the field or coming
/// out of the tree line, sometimes fleeing together.
fn draw_herd(farm: &Farm, cam: &Camera, r: &mut Rand, out: &mut Vec<Deer>) {
    let intr = cam.intrinsics();
    let (w, h) = (f64::from(intr.width_px), f64::from(intr.height_px));
    let Some(centre) = cam
        .ground_point([r.range(0.1, 0.9) * w, r.range(0.15, 0.95) * h])
        .map(|g| g.truncate())
    else {
        return;
    };
    let size = herd_size(r);
    let heading = r.range(0.0, std::f64::consts::TAU);
    let fleeing = r.chance(0.1);
    let coat = r.uniform();
    for _ in 0..size {
        for _ in 0..20 {
            let a = r.range(0.0, std::f64::consts::TAU);
            let d = r.range(0.0, 2.0 + size as f64 * 1.5);
            let p = centre + DVec2::new(a.cos(), a.sin()) * d;
            let clear = out
                .iter()
                .all(|o| DVec2::from_array(o.position_m).distance(p) > 1.2);
            if !clear || !standable(farm, p) {
                continue;
            }
            let fawn = r.chance(0.2);
            out.push(Deer {
                position_m: p.to_array(),
                heading_rad: heading + r.normal() * if fleeing { 0.2 } else { 0.8 },
                pose: if fleeing {
                    DeerPose::Running
                } else {
                    draw_pose(r)
                },
                scale: if fawn {
                    r.range(0.55, 0.7)
                } else {
                    r.range(0.85, 1.15)
                },
                coat: (coat + r.normal() * 0.1).clamp(0.0, 1.0),
                shade: r.range(0.8, 1.2),
                stride: r.uniform(),
            });
            break;
        }
    }
}

/// Image `index` of a dataset from `spec`.
pub fn shot(farm: &Farm, spec: &Spec, intr: guard_core::camera::Intrinsics, index: usize) -> Shot {
    let mut r = Rand::new(spec.seed, 0x4941_0000_0000 + index as u64);
    let kind = spec.lights[r.below(spec.lights.len())];
    let light = draw_light(kind, &mut r, index);
    let p = point_in_farm(farm, &mut r);
    let pose = CameraPose {
        position_m: [p.x, p.y, r.range(spec.altitude_m[0], spec.altitude_m[1])],
        yaw_rad: r.range(0.0, std::f64::consts::TAU),
        pitch_rad: r.range(spec.pitch_deg[0], spec.pitch_deg[1]).to_radians(),
    };
    let cam = Camera::new(intr, &pose);
    let mut deer = Vec::new();
    if r.chance(0.88) {
        draw_herd(farm, &cam, &mut r, &mut deer);
        if r.chance(0.15) {
            draw_herd(farm, &cam, &mut r, &mut deer);
        }
    }
    Shot {
        pose,
        light,
        deer,
        style: style_for(spec.seed, index / STYLE_EVERY, spec.marker),
    }
}

/// YOLO label lines of a frame (deer that count only).
pub fn yolo_lines(frame: &Frame) -> String {
    let (w, h) = (f64::from(frame.width), f64::from(frame.height));
    let mut s = String::new();
    for l in frame.labels.iter().filter(|l| !l.ignore) {
        let b = l.box_px.map(f64::from);
        s += &format!(
            "0 {:.6} {:.6} {:.6} {:.6}\n",
            (b[0] + b[2]) / 2.0 / w,
            (b[1] + b[3]) / 2.0 / h,
            (b[2] - b[0]) / w,
            (b[3] - b[1]) / h
        );
    }
    s
}

#[derive(Serialize)]
struct CocoImage {
    id: usize,
    file_name: String,
    width: u32,
    height: u32,
    light: LightKind,
    camera: CameraPose,
    style_seed: u64,
}

#[derive(Serialize)]
struct CocoAnnotation {
    id: usize,
    image_id: usize,
    category_id: u32,
    bbox: [u32; 4],
    area: u32,
    iscrowd: u8,
    ignore: bool,
    visible_fraction: f64,
    distance_m: f64,
    pose: DeerPose,
    scale: f64,
}

#[derive(Serialize)]
struct CocoCategory {
    id: u32,
    name: &'static str,
    supercategory: &'static str,
}

#[derive(Serialize)]
struct Coco {
    info: serde_json::Value,
    images: Vec<CocoImage>,
    annotations: Vec<CocoAnnotation>,
    categories: Vec<CocoCategory>,
}

/// What a dataset run made.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Images written.
    pub images: usize,
    /// Of them, in the validation split.
    pub val_images: usize,
    /// Images with no deer that counts.
    pub background_images: usize,
    /// Deer labelled (that count).
    pub deer: usize,
    /// Deer in view but ignored (too small or hidden).
    pub ignored: usize,
    /// Images per light.
    pub by_light: Vec<(LightKind, usize)>,
    /// The adapter it ran on.
    pub adapter: String,
}

fn io(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Renders a dataset into `out`, calling `progress(done, total)` after each
/// image.
pub fn write_dataset(
    renderer: &Renderer,
    farm: &Farm,
    spec: &Spec,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Summary, RenderError> {
    for split in ["train", "val"] {
        for kind in ["images", "labels"] {
            let d = out.join(kind).join(split);
            std::fs::create_dir_all(&d).map_err(|e| io(&d, e))?;
        }
    }
    let intr = renderer.intrinsics();
    let mut model = None;
    let mut coco = Coco {
        info: serde_json::json!({
            "description": format!("GUARD synthetic deer, farm '{}', seed {}", farm.name, spec.seed),
            "adapter": renderer.adapter(),
        }),
        images: Vec::new(),
        annotations: Vec::new(),
        categories: vec![CocoCategory {
            id: 1,
            name: "deer",
            supercategory: "animal",
        }],
    };
    let mut sheet = Vec::new();
    let mut summary = Summary {
        images: 0,
        val_images: 0,
        background_images: 0,
        deer: 0,
        ignored: 0,
        by_light: spec.lights.iter().map(|k| (*k, 0)).collect(),
        adapter: renderer.adapter().to_string(),
    };
    for i in 0..spec.n {
        let s = shot(farm, spec, intr, i);
        if i % STYLE_EVERY == 0 || model.is_none() {
            model = Some(renderer.load_farm(farm, &s.style));
        }
        let Some(m) = &model else { continue };
        let frame = renderer.render(m, &s.deer, &s.pose, &s.light)?;
        let split = if spec.val_every > 0 && i % spec.val_every == spec.val_every - 1 {
            "val"
        } else {
            "train"
        };
        let name = format!("guard_{}_{i:05}", spec.seed);
        let img = out.join("images").join(split).join(format!("{name}.png"));
        frame.write_rgb(&img)?;
        let lbl = out.join("labels").join(split).join(format!("{name}.txt"));
        std::fs::write(&lbl, yolo_lines(&frame)).map_err(|e| io(&lbl, e))?;
        coco.images.push(CocoImage {
            id: i + 1,
            file_name: format!("images/{split}/{name}.png"),
            width: frame.width,
            height: frame.height,
            light: s.light.kind,
            camera: s.pose,
            style_seed: s.style.seed,
        });
        let counted = frame.labels.iter().filter(|l| !l.ignore).count();
        for l in &frame.labels {
            let b = l.box_px;
            coco.annotations.push(CocoAnnotation {
                id: coco.annotations.len() + 1,
                image_id: i + 1,
                category_id: 1,
                bbox: [b[0], b[1], b[2] - b[0], b[3] - b[1]],
                area: l.visible_px,
                iscrowd: u8::from(l.ignore),
                ignore: l.ignore,
                visible_fraction: l.visible_fraction,
                distance_m: l.distance_m,
                pose: s.deer[l.index].pose,
                scale: s.deer[l.index].scale,
            });
        }
        summary.images += 1;
        summary.val_images += usize::from(split == "val");
        summary.background_images += usize::from(counted == 0);
        summary.deer += counted;
        summary.ignored += frame.labels.len() - counted;
        if let Some(e) = summary.by_light.iter_mut().find(|e| e.0 == s.light.kind) {
            e.1 += 1;
        }
        if sheet.len() < 16 {
            sheet.push(frame);
        }
        progress(i + 1, spec.n);
    }
    let abs = std::fs::canonicalize(out).map_err(|e| io(out, e))?;
    let yaml = format!(
        "# GUARD synthetic deer dataset (guard render dataset), seed {}\npath: {}\ntrain: images/train\nval: images/val\nnames:\n  0: deer\n",
        spec.seed,
        serde_json::to_string(&abs.display().to_string()).unwrap_or_default()
    );
    let y = out.join("data.yaml");
    std::fs::write(&y, yaml).map_err(|e| io(&y, e))?;
    let c = out.join("annotations.json");
    let text = serde_json::to_string(&coco).map_err(|e| io(&c, e))?;
    std::fs::write(&c, text).map_err(|e| io(&c, e))?;
    if !sheet.is_empty() {
        contact_sheet(&sheet, &out.join("contact_sheet.png"))?;
    }
    Ok(summary)
}

/// Up to 16 frames in a 4 x 4 grid at half size, labels drawn (green
/// counted, orange ignored).
pub fn contact_sheet(frames: &[Frame], path: &Path) -> Result<(), RenderError> {
    let (fw, fh) = (frames[0].width as usize, frames[0].height as usize);
    let (tw, th) = (fw / 2, fh / 2);
    let cols = 4.min(frames.len());
    let rows = frames.len().div_ceil(cols);
    let (w, h) = (cols * tw, rows * th);
    let mut rgb = vec![0u8; w * h * 3];
    for (k, f) in frames.iter().enumerate() {
        let mut img = f.rgb.clone();
        for l in &f.labels {
            let c = if l.ignore {
                [255, 140, 0]
            } else {
                [40, 255, 40]
            };
            crate::frame::draw_box(&mut img, f.width, f.height, l.box_px, c, 2);
        }
        let (ox, oy) = ((k % cols) * tw, (k / cols) * th);
        for y in 0..th {
            for x in 0..tw {
                let s = ((y * 2) * fw + x * 2) * 3;
                let d = ((oy + y) * w + ox + x) * 3;
                rgb[d..d + 3].copy_from_slice(&img[s..s + 3]);
            }
        }
    }
    write_png(path, w as u32, h as u32, 3, &rgb)
}
