//! `guard render`: labelled synthetic datasets and single camera views.
//!
//! Reads the farm map, hands the scene to `guard-render` and writes files;
//! what is drawn and how labels are made is the renderer's business.

use crate::files::read_farm;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use guard_core::camera::{CameraPose, Intrinsics};
use guard_render::dataset::{Spec, View, write_dataset};
use guard_render::{Deer, DeerPose, Dictionary, Light, LightKind, Marker, Renderer, Style};
use std::io::Write;
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum RenderCmd {
    /// Render a labelled dataset: images, YOLO labels, data.yaml, COCO
    /// annotations and a contact sheet.
    Dataset(DatasetArgs),
    /// Render one camera view (and optionally its ids, depth and labels).
    Frame(FrameArgs),
}

#[derive(Args, Debug)]
pub struct MarkerArgs {
    /// ArUco dictionary of the dock marker (DICT_4X4_50, DICT_5X5_100,
    /// DICT_6X6_250).
    #[arg(long, default_value = "DICT_4X4_50")]
    marker_dict: String,
    /// ArUco id of the dock marker.
    #[arg(long, default_value_t = 0)]
    marker_id: u32,
    /// Side of the dock marker's black square, metres.
    #[arg(long, default_value_t = 0.16)]
    marker_side_m: f64,
}

impl MarkerArgs {
    fn marker(&self) -> Result<Marker> {
        let m = Marker {
            dictionary: Dictionary::parse(&self.marker_dict)
                .map_err(|e| anyhow::anyhow!("--marker-dict: {e}"))?,
            id: self.marker_id,
            side_m: self.marker_side_m,
        };
        m.validate()
            .map_err(|e| anyhow::anyhow!("--marker-id/--marker-side-m: {e}"))?;
        Ok(m)
    }
}

#[derive(Args, Debug)]
pub struct CameraArgs {
    /// Image side, pixels.
    #[arg(long, default_value_t = 640)]
    size: u32,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = 90.0)]
    hfov_deg: f64,
    /// Draw each frame N x N times larger and give each pixel the mean
    /// light of its samples, as a camera's pixel integrates light over its
    /// area (edges fall between pixels where they are); 1: off.
    #[arg(long, default_value_t = 1)]
    supersample: u32,
}

#[derive(Args, Debug)]
pub struct DatasetArgs {
    /// The farm map (GeoJSON).
    #[arg(long)]
    farm: PathBuf,
    /// Images to render.
    #[arg(long, default_value_t = 2000)]
    n: usize,
    /// Seed: the same seed renders the same dataset.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    camera: CameraArgs,
    /// Lights to draw from, comma-separated.
    #[arg(long, default_value = "day,dusk,night")]
    light: String,
    /// Every N-th image goes to the validation split (0: none).
    #[arg(long, default_value_t = 10)]
    val_every: usize,
    /// Viewpoints to draw from, comma-separated: drone (the patrol, 10-30 m
    /// up), oblique (a low drone, 2.5-10 m), ground (a camera 0.4-2.2 m up,
    /// like a camera trap). The low views add distractors: turkeys, dogs,
    /// cattle, people, bales, stumps.
    #[arg(long, default_value = "drone")]
    view: String,
    #[command(flatten)]
    marker: MarkerArgs,
}

#[derive(Args, Debug)]
pub struct FrameArgs {
    /// The farm map (GeoJSON).
    #[arg(long)]
    farm: PathBuf,
    /// Camera east of the farm origin, metres.
    #[arg(long)]
    x: f64,
    /// Camera north of the farm origin, metres.
    #[arg(long)]
    y: f64,
    /// Camera height above ground, metres.
    #[arg(long)]
    alt: f64,
    /// Heading of the camera, degrees clockwise from north (as PX4's yaw).
    #[arg(long, default_value_t = 0.0)]
    yaw: f64,
    /// Gimbal pitch, degrees (0 level, -90 straight down).
    #[arg(long, default_value_t = -60.0)]
    pitch: f64,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    camera: CameraArgs,
    /// day, dusk or night.
    #[arg(long, default_value = "day")]
    light: String,
    /// Haze extinction per metre (0.01: light haze).
    #[arg(long, default_value_t = 0.0)]
    haze: f64,
    /// Sensor noise, standard deviation (0..1 of full scale); the light's
    /// nominal noise when not given.
    #[arg(long)]
    noise: Option<f64>,
    /// Farm look seed.
    #[arg(long, default_value_t = 0)]
    style_seed: u64,
    /// A deer: X,Y[,POSE[,HEADING_DEG]] (pose: standing, grazing, walking,
    /// running, lying; heading clockwise from north). Repeatable.
    #[arg(long = "deer")]
    deer: Vec<String>,
    /// Also write the id mask as a false-colour PNG.
    #[arg(long)]
    ids: Option<PathBuf>,
    /// Also write depth as a 16-bit PNG in millimetres.
    #[arg(long)]
    depth: Option<PathBuf>,
    /// Also write the deer labels as JSON.
    #[arg(long)]
    labels: Option<PathBuf>,
    #[command(flatten)]
    marker: MarkerArgs,
}

impl CameraArgs {
    fn intrinsics(&self) -> Result<Intrinsics> {
        let (size, hfov_deg) = (self.size, self.hfov_deg);
        if !(16..=4096).contains(&size) {
            bail!("--size {size}: expected 16..=4096 pixels");
        }
        if !(hfov_deg.is_finite() && (10.0..=160.0).contains(&hfov_deg)) {
            bail!("--hfov-deg {hfov_deg}: expected 10..=160 degrees");
        }
        Ok(Intrinsics {
            width_px: size,
            height_px: size,
            hfov_deg,
        })
    }
}

fn renderer(camera: &CameraArgs) -> Result<Renderer> {
    let intr = camera.intrinsics()?;
    let r = Renderer::supersampled(intr, camera.supersample).map_err(|e| match e {
        guard_render::RenderError::Supersample { .. } => anyhow::anyhow!("--supersample: {e}"),
        e => anyhow::Error::new(e).context("cannot start the renderer"),
    })?;
    eprintln!("rendering on {}", r.adapter());
    Ok(r)
}

fn parse_deer(s: &str) -> Result<Deer> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let num = |k: usize, what: &str| -> Result<f64> {
        let v: f64 = parts[k]
            .parse()
            .with_context(|| format!("--deer '{s}': {what} '{}' is not a number", parts[k]))?;
        if !v.is_finite() {
            bail!("--deer '{s}': {what} must be finite");
        }
        Ok(v)
    };
    if !(2..=4).contains(&parts.len()) {
        bail!("--deer '{s}': expected X,Y[,POSE[,HEADING_DEG]]");
    }
    let pose = match parts.get(2).copied().unwrap_or("standing") {
        "standing" => DeerPose::Standing,
        "grazing" => DeerPose::Grazing,
        "walking" => DeerPose::Walking,
        "running" => DeerPose::Running,
        "lying" => DeerPose::Lying,
        p => bail!("--deer '{s}': pose '{p}' is not standing, grazing, walking, running or lying"),
    };
    let heading = if parts.len() == 4 {
        num(3, "heading")?
    } else {
        0.0
    };
    Ok(Deer {
        position_m: [num(0, "x")?, num(1, "y")?],
        heading_rad: (90.0 - heading).to_radians(),
        pose,
        scale: 1.0,
        coat: 0.3,
        shade: 1.0,
        stride: 0.25,
    })
}

fn check_finite(name: &str, v: f64) -> Result<f64> {
    if !v.is_finite() {
        bail!("--{name} must be a finite number, got {v}");
    }
    Ok(v)
}

/// Runs `guard render ...`.
pub fn run(cmd: RenderCmd) -> Result<()> {
    match cmd {
        RenderCmd::Dataset(a) => dataset(a),
        RenderCmd::Frame(a) => frame(a),
    }
}

fn dataset(a: DatasetArgs) -> Result<()> {
    let farm = read_farm(&a.farm)?;
    let lights = LightKind::parse_list(&a.light).map_err(|e| anyhow::anyhow!("--light: {e}"))?;
    if a.n == 0 {
        bail!("--n 0: nothing to render");
    }
    let marker = a.marker.marker()?;
    let r = renderer(&a.camera)?;
    let mut spec = Spec::new(a.n, a.seed, lights);
    spec.views = View::parse_list(&a.view).map_err(|e| anyhow::anyhow!("--view: {e}"))?;
    spec.val_every = a.val_every;
    spec.marker = marker;
    let started = std::time::Instant::now();
    let mut progress = |done: usize, total: usize| {
        if done.is_multiple_of(10) || done == total {
            let w = 30 * done / total;
            eprint!(
                "\r[{}{}] {done}/{total} images, {:.1} s",
                "#".repeat(w),
                " ".repeat(30 - w),
                started.elapsed().as_secs_f64()
            );
            let _ = std::io::stderr().flush();
        }
    };
    let s = write_dataset(&r, &farm, &spec, &a.out, &mut progress)
        .with_context(|| format!("rendering the dataset into {}", a.out.display()))?;
    eprintln!();
    println!(
        "{} images ({} for validation, {} without deer), {} deer labelled, {} too small, hidden or faint \
         (ignored), into {} in {:.1} s",
        s.images,
        s.val_images,
        s.background_images,
        s.deer,
        s.ignored,
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn frame(a: FrameArgs) -> Result<()> {
    let farm = read_farm(&a.farm)?;
    let kind = LightKind::parse(&a.light).map_err(|e| anyhow::anyhow!("--light: {e}"))?;
    for (n, v) in [("x", a.x), ("y", a.y), ("yaw", a.yaw), ("pitch", a.pitch)] {
        check_finite(n, v)?;
    }
    if !(a.alt.is_finite() && a.alt > 0.05 && a.alt <= 500.0) {
        bail!("--alt {}: expected above 0.05 m and at most 500 m", a.alt);
    }
    if !(-90.0..=30.0).contains(&a.pitch) {
        bail!(
            "--pitch {}: expected -90 (straight down) to 30 degrees",
            a.pitch
        );
    }
    if !(a.haze.is_finite() && (0.0..=1.0).contains(&a.haze)) {
        bail!("--haze {}: expected 0..=1 per metre", a.haze);
    }
    let mut light = Light::nominal(kind);
    light.haze_per_m = a.haze;
    if let Some(n) = a.noise {
        if !(n.is_finite() && (0.0..=0.5).contains(&n)) {
            bail!("--noise {n}: expected 0..=0.5");
        }
        light.noise_sigma = n;
    }
    let deer = a
        .deer
        .iter()
        .map(|s| parse_deer(s))
        .collect::<Result<Vec<_>>>()?;
    let style = Style {
        seed: a.style_seed,
        marker: a.marker.marker()?,
        ..Style::default()
    };
    let r = renderer(&a.camera)?;
    let model = r.load_farm(&farm, &style);
    let pose = CameraPose {
        position_m: [a.x, a.y, a.alt],
        yaw_rad: (90.0 - a.yaw).to_radians(),
        pitch_rad: a.pitch.to_radians(),
    };
    let f = r.render(&model, &deer, &pose, &light)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    f.write_rgb(&a.out)?;
    if let Some(p) = &a.ids {
        f.write_ids(p)?;
    }
    if let Some(p) = &a.depth {
        f.write_depth(p)?;
    }
    let labels = serde_json::to_string_pretty(&f.labels)?;
    if let Some(p) = &a.labels {
        crate::files::write_file(p, &labels)?;
    }
    println!(
        "{}: {} x {}, {} deer in view ({} counted)",
        a.out.display(),
        f.width,
        f.height,
        f.labels.len(),
        f.labels.iter().filter(|l| !l.ignore).count()
    );
    Ok(())
}
