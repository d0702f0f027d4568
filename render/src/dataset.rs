//! Labelled datasets for training and evaluating the detector: camera poses
//! drawn like a patrolling drone's, or from low cameras (the ground, a low
//! drone) with woodland clutter and distractor animals; deer placed like the
//! twin's herds; and the files Ultralytics and COCO tools read.
//!
//! Layout of a dataset folder:
//! `images/{train,val}/NAME.png`, `labels/{train,val}/NAME.txt` (YOLO: class
//! cx cy w h, normalised; only deer that count), `data.yaml`,
//! `annotations.json` (COCO, every deer in view, with `ignore` and
//! `iscrowd` set for those too small, hidden or faint, each one's contrast,
//! and the light and camera of each image), and `contact_sheet.png`.
//!
//! Everything is drawn from the seed: image `i` uses its own stream, so the
//! same seed gives the same dataset.

use crate::animals::{Other, OtherKind};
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
    /// Viewpoints to draw from (each image draws one when there are
    /// several).
    pub views: Vec<View>,
    /// The dock marker.
    pub marker: Marker,
}

impl Spec {
    /// `n` images from `seed` in `lights`, from the patrolling drone
    /// ([`View::Drone`]), every tenth image for validation.
    pub fn new(n: usize, seed: u64, lights: Vec<LightKind>) -> Spec {
        Spec {
            n,
            seed,
            lights,
            val_every: 10,
            views: vec![View::Drone],
            marker: Marker::default(),
        }
    }
}

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum View {
    /// The patrolling drone: 10-30 m up (the planner flies at 15 m), the
    /// gimbal 40-90 degrees down (the mission's default is 60).
    Drone,
    /// A low drone: 2.5-10 m up, the gimbal 12-40 degrees down, deer
    /// 4-60 m away.
    Oblique,
    /// A camera on a post or held by hand: 0.4-2.2 m up, level to 20
    /// degrees down, deer 1.2-20 m away (a camera trap's range: a deer often
    /// fills a third of the frame), seen from every side.
    Ground,
}

impl View {
    /// Every view.
    pub const ALL: [View; 3] = [View::Drone, View::Oblique, View::Ground];

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            View::Drone => "drone",
            View::Oblique => "oblique",
            View::Ground => "ground",
        }
    }

    /// Parses a comma-separated list of views.
    pub fn parse_list(s: &str) -> Result<Vec<View>, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim) {
            let v = View::ALL
                .into_iter()
                .find(|v| v.name() == part)
                .ok_or_else(|| format!("'{part}' is not a view (drone, oblique, ground)"))?;
            if !out.contains(&v) {
                out.push(v);
            }
        }
        Ok(out)
    }

    /// Camera height range, metres above ground.
    fn altitude_m(self) -> [f64; 2] {
        match self {
            View::Drone => [10.0, 30.0],
            View::Oblique => [2.5, 10.0],
            View::Ground => [0.4, 2.2],
        }
    }

    /// Gimbal pitch range, degrees (negative looks down).
    fn pitch_deg(self) -> [f64; 2] {
        match self {
            View::Drone => [-90.0, -40.0],
            View::Oblique => [-40.0, -12.0],
            View::Ground => [-20.0, 0.0],
        }
    }

    /// Distance range of a herd's centre from the camera, metres, for the
    /// low views (the drone's herds are placed by pixel).
    fn herd_range_m(self) -> [f64; 2] {
        match self {
            View::Drone => [0.0, 0.0],
            View::Oblique => [4.0, 60.0],
            View::Ground => [1.2, 20.0],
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
    /// Where it looks from.
    pub view: View,
    /// Deer in the scene.
    pub deer: Vec<Deer>,
    /// Other animals and things that are not deer.
    pub others: Vec<Other>,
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
fn draw_herd(farm: &Farm, cam: &Camera, view: View, r: &mut Rand, out: &mut Vec<Deer>) {
    let Some(centre) = in_view(cam, view, r) else {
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

/// A ground point in `cam`'s view: under a random pixel from the drone, at a
/// random distance and bearing inside the field of view from low views.
fn in_view(cam: &Camera, view: View, r: &mut Rand) -> Option<DVec2> {
    let intr = cam.intrinsics();
    if view == View::Drone {
        let (w, h) = (f64::from(intr.width_px), f64::from(intr.height_px));
        return cam
            .ground_point([r.range(0.1, 0.9) * w, r.range(0.15, 0.95) * h])
            .map(|g| g.truncate());
    }
    Some(at_range(cam, view.herd_range_m(), r))
}

/// A ground point in a low camera's field of view, `range` metres away
/// (log-uniform: as many near the camera as far from it).
fn at_range(cam: &Camera, [near, far]: [f64; 2], r: &mut Rand) -> DVec2 {
    let intr = cam.intrinsics();
    let d = (r.range(near.ln(), far.ln())).exp();
    let fwd = cam.axes().2.truncate().normalize_or_zero();
    let half = (intr.hfov_deg.to_radians() / 2.0) * 0.85;
    let a = r.range(-half, half);
    let (s, c) = a.sin_cos();
    let dir = DVec2::new(fwd.x * c - fwd.y * s, fwd.x * s + fwd.y * c);
    cam.centre().truncate() + dir * d
}

/// Woodland clutter for a low camera: in about half the shots a wood's
/// edge (trunks, bushes, logs), and tall grass near the lens in some.
fn draw_clutter(farm: &Farm, cam: &Camera, r: &mut Rand, out: &mut Vec<Other>) {
    let mut put = |kind: OtherKind, n: usize, range: [f64; 2], r: &mut Rand| {
        let tint = r.uniform();
        for _ in 0..n {
            let p = at_range(cam, range, r);
            if standable(farm, p) {
                out.push(Other {
                    kind,
                    position_m: p.to_array(),
                    heading_rad: r.range(0.0, std::f64::consts::TAU),
                    scale: r.range(0.6, 1.4),
                    tint: (tint + r.normal() * 0.15).clamp(0.0, 1.0),
                });
            }
        }
    };
    if r.chance(0.55) {
        let n = 6 + r.below(30);
        put(OtherKind::Trunk, n, [3.0, 60.0], r);
        let n = 2 + r.below(12);
        put(OtherKind::Bush, n, [2.5, 45.0], r);
        let n = r.below(3);
        put(OtherKind::Log, n, [3.0, 25.0], r);
    }
    if r.chance(0.4) {
        let n = 5 + r.below(40);
        put(OtherKind::Grass, n, [0.8, 10.0], r);
    }
}

/// Distractors in view: now and then a few turkeys, a dog or fox, a cow,
/// a person, hay bales or stumps.
fn draw_others(farm: &Farm, cam: &Camera, view: View, r: &mut Rand) -> Vec<Other> {
    let mut out = Vec::new();
    if !r.chance(0.45) {
        return out;
    }
    let groups = 1 + r.below(2);
    for _ in 0..groups {
        // Distractors only: clutter is drawn by draw_clutter.
        let kind = OtherKind::ALL[r.below(OtherKind::ALL.len())];
        let Some(centre) = in_view(cam, view, r) else {
            continue;
        };
        let count = match kind {
            OtherKind::Turkey => 1 + r.below(5),
            OtherKind::Cow | OtherKind::HayBale => 1 + r.below(3),
            _ => 1,
        };
        let tint = r.uniform();
        for _ in 0..count {
            let a = r.range(0.0, std::f64::consts::TAU);
            let p = centre + DVec2::new(a.cos(), a.sin()) * r.range(0.0, 1.0 + count as f64);
            if !standable(farm, p) {
                continue;
            }
            out.push(Other {
                kind,
                position_m: p.to_array(),
                heading_rad: r.range(0.0, std::f64::consts::TAU),
                scale: r.range(0.8, 1.2),
                tint: (tint + r.normal() * 0.1).clamp(0.0, 1.0),
            });
        }
    }
    out
}

/// Image `index` of a dataset from `spec`.
pub fn shot(farm: &Farm, spec: &Spec, intr: guard_core::camera::Intrinsics, index: usize) -> Shot {
    let mut r = Rand::new(spec.seed, 0x4941_0000_0000 + index as u64);
    let kind = spec.lights[r.below(spec.lights.len())];
    let light = draw_light(kind, &mut r, index);
    let p = point_in_farm(farm, &mut r);
    // A drone-only set draws no view, so it keeps the draws it always had.
    let view = match spec.views.as_slice() {
        [] => View::Drone,
        [v] => *v,
        vs => vs[r.below(vs.len())],
    };
    let (alt, pitch) = (view.altitude_m(), view.pitch_deg());
    let mut light = light;
    if light.kind == LightKind::Night && view != View::Drone {
        // The illuminator's reach is set for the patrol's 10-30 m; a low
        // camera sees deer a few metres off, as a camera trap does.
        light.exposure *= r.range(0.01, 0.08);
    }
    let pose = CameraPose {
        position_m: [p.x, p.y, r.range(alt[0], alt[1])],
        yaw_rad: r.range(0.0, std::f64::consts::TAU),
        pitch_rad: r.range(pitch[0], pitch[1]).to_radians(),
    };
    let cam = Camera::new(intr, &pose);
    let mut deer = Vec::new();
    if r.chance(0.88) {
        draw_herd(farm, &cam, view, &mut r, &mut deer);
        if r.chance(0.15) {
            draw_herd(farm, &cam, view, &mut r, &mut deer);
        }
    }
    // Distractors only where asked for a low view, so drone-only sets keep
    // their draws.
    let others = if view == View::Drone {
        Vec::new()
    } else {
        let mut o = draw_others(farm, &cam, view, &mut r);
        draw_clutter(farm, &cam, &mut r, &mut o);
        o
    };
    Shot {
        pose,
        light,
        view,
        deer,
        others,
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
    view: View,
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
    contrast_snr: f64,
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
    /// Deer in view but ignored (too small, hidden or faint).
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

/// The share of a night frame's pixels that may be saturated before it is
/// rendered again darker.
const SATURATED_MAX: f64 = 0.05;

/// Renders a shot. A night frame from a low camera, where the illuminator
/// lights grass and trunks a metre or two from the lens, is rendered again
/// at a third of the exposure until no more than 5 % of its pixels are
/// saturated, at most three times: a camera trap's auto-exposure.
pub fn render_exposed(
    renderer: &Renderer,
    farm: &crate::FarmModel,
    s: &Shot,
) -> Result<Frame, RenderError> {
    let mut light = s.light;
    let mut frame = renderer.render_with_others(farm, &s.deer, &s.others, &s.pose, &light)?;
    if light.kind != LightKind::Night || s.view == View::Drone {
        return Ok(frame);
    }
    for _ in 0..3 {
        let pixels = frame.rgb.len() / 3;
        let saturated = frame.rgb.chunks_exact(3).filter(|p| p[0] >= 250).count();
        if saturated as f64 <= SATURATED_MAX * pixels as f64 {
            break;
        }
        light.exposure /= 3.0;
        frame = renderer.render_with_others(farm, &s.deer, &s.others, &s.pose, &light)?;
    }
    Ok(frame)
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
        let frame = render_exposed(renderer, m, &s)?;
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
            view: s.view,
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
                contrast_snr: l.contrast_snr,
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

#[cfg(test)]
mod tests {
    use super::*;
    use guard_core::camera::Intrinsics;
    use guard_core::farm::geojson::parse_farm;

    fn paper_farm() -> Farm {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fixtures/farms/guard-paper.geojson"
        ))
        .expect("fixture");
        parse_farm(&text).expect("farm")
    }

    #[test]
    fn views_parse_from_a_list_and_unknown_ones_are_named() {
        assert_eq!(
            View::parse_list("ground, drone,ground"),
            Ok(vec![View::Ground, View::Drone])
        );
        let err = View::parse_list("drone,satellite").expect_err("unknown");
        assert!(
            err.contains("'satellite'") && err.contains("oblique"),
            "{err}"
        );
    }

    #[test]
    fn low_views_put_the_herd_in_front_of_the_camera_at_its_range() {
        let farm = paper_farm();
        let intr = Intrinsics {
            width_px: 512,
            height_px: 512,
            hfov_deg: 60.0,
        };
        for view in [View::Ground, View::Oblique] {
            let mut spec = Spec::new(200, 3, vec![LightKind::Day]);
            spec.views = vec![view];
            let (mut with_deer, mut seen) = (0, 0);
            for i in 0..spec.n {
                let s = shot(&farm, &spec, intr, i);
                assert_eq!(s.view, view);
                let [lo, hi] = view.altitude_m();
                assert!((lo..=hi).contains(&s.pose.position_m[2]), "{view:?}");
                if s.deer.is_empty() {
                    continue;
                }
                with_deer += 1;
                let cam = Camera::new(intr, &s.pose);
                // Some part of a deer, hooves to head, in the frame.
                let in_frame = s.deer.iter().any(|d| {
                    [0.2, 0.7, 1.2].into_iter().any(|z| {
                        let p = glam::DVec3::new(d.position_m[0], d.position_m[1], z);
                        cam.project(p).is_some_and(|(px, _)| {
                            (0.0..512.0).contains(&px[0]) && (0.0..512.0).contains(&px[1])
                        })
                    })
                });
                seen += usize::from(in_frame);
                let far = view.herd_range_m()[1] + 2.0 + 7.0 * 1.5;
                for d in &s.deer {
                    let r = DVec2::from_array(d.position_m).distance(cam.centre().truncate());
                    assert!(r <= far, "{view:?}: a deer {r} m away");
                }
            }
            assert!(with_deer > 150, "{view:?}: {with_deer} shots with deer");
            // A herd a metre or two from a ground camera spreads wider
            // than its view: then every deer may be just out of frame.
            assert!(
                seen as f64 > 0.8 * with_deer as f64,
                "{view:?}: {seen} of {with_deer} shots have a deer in frame"
            );
        }
    }

    #[test]
    fn the_patrol_view_draws_no_distractors_and_low_views_do() {
        let farm = paper_farm();
        let intr = Intrinsics::default();
        let drone = Spec::new(100, 4, vec![LightKind::Day]);
        assert!((0..100).all(|i| shot(&farm, &drone, intr, i).others.is_empty()));
        let mut low = drone.clone();
        low.views = vec![View::Ground];
        let shots: Vec<Shot> = (0..100).map(|i| shot(&farm, &low, intr, i)).collect();
        let with = |kinds: &[OtherKind]| {
            shots
                .iter()
                .filter(|s| s.others.iter().any(|o| kinds.contains(&o.kind)))
                .count()
        };
        let animals = with(&OtherKind::ALL);
        assert!(
            (20..80).contains(&animals),
            "{animals} of 100 low shots with distractors"
        );
        let woods = with(&[OtherKind::Trunk]);
        assert!(
            (30..80).contains(&woods),
            "{woods} of 100 low shots at a wood's edge"
        );
    }
}
