//! `guard detect`: the ONNX detector on image files, detections as JSON,
//! optionally annotated PNGs.

use anyhow::{Context, Result, bail};
use clap::Args;
use guard_adapters::onnx::{Detector, DetectorConfig, Light, RgbImage, Thresholds, read_card};
use guard_core::vision::Detection;
use guard_core::vision::tiles::Tiling;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct DetectArgs {
    /// The model (ONNX, a YOLOv8/11 or YOLOv5 export).
    #[arg(long)]
    model: PathBuf,
    /// Images (PNG or JPEG) or folders of them.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Confidence threshold for every frame; the model card's when not
    /// given (its night one for greyscale infrared frames, if it has one).
    #[arg(long)]
    threshold: Option<f64>,
    /// ONNX Runtime threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Sliced inference: `card` (the model card's tiling, if any), `none`,
    /// or tiles of PX frame pixels (`PX` or `PX:OVERLAP`).
    #[arg(long, default_value = "card", value_parser = parse_tile)]
    tile: TileArg,
    /// Write annotated PNGs into this folder.
    #[arg(long)]
    draw: Option<PathBuf>,
    /// Treat the images as consecutive frames of a still camera and track
    /// deer across them (IoU tracker: confirmed after 3 hits, dropped after
    /// 5 misses).
    #[arg(long)]
    track: bool,
}

/// How a command tiles frames (`--tile`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TileArg {
    /// As the model card says (no tiling without a card or its `tiling`).
    Card,
    /// The whole frame only.
    None,
    /// These tiles.
    Given(Tiling),
}

/// Parses `--tile`: `card`, `none`, `PX` or `PX:OVERLAP`.
pub fn parse_tile(s: &str) -> std::result::Result<TileArg, String> {
    match s {
        "card" => return Ok(TileArg::Card),
        "none" => return Ok(TileArg::None),
        _ => {}
    }
    let (px, overlap) = match s.split_once(':') {
        Some((p, o)) => (p, Some(o)),
        None => (s, None),
    };
    let px: u32 = px
        .parse()
        .map_err(|_| format!("'{s}': expected card, none, PX or PX:OVERLAP (e.g. 384:0.2)"))?;
    let mut t = Tiling::of(px);
    if let Some(o) = overlap {
        t.overlap = o
            .parse()
            .map_err(|_| format!("'{s}': the overlap '{o}' is not a number"))?;
    }
    t.check().map_err(|e| format!("'{s}': {e}"))?;
    Ok(TileArg::Given(t))
}

/// The tiling a model is run with: `arg`'s, or its card's.
pub fn tiling(model: &Path, arg: TileArg) -> Result<Option<Tiling>> {
    Ok(match arg {
        TileArg::None => None,
        TileArg::Given(t) => Some(t),
        TileArg::Card => read_card(model)?.and_then(|c| c.tiling),
    })
}

/// Loads a detector with a confidence floor for each light and its tiling.
pub fn load(
    model: &Path,
    threads: usize,
    min_confidence: Thresholds,
    tiling: Option<Tiling>,
) -> Result<Detector> {
    if !(1..=256).contains(&threads) {
        bail!("--threads {threads}: expected 1..=256");
    }
    let det = Detector::load(
        model,
        DetectorConfig {
            threads,
            min_confidence,
            tiling,
            ..DetectorConfig::default()
        },
    )?;
    eprintln!("detector: {} on {}", model.display(), det.provider());
    Ok(det)
}

/// The thresholds a model is run at: `given` (`--threshold`) for every
/// light, else its card's, else `fallback`; and the card. A given one
/// outside 0..=1 is refused.
pub fn thresholds(
    model: &Path,
    given: Option<f64>,
    fallback: f64,
) -> Result<(Thresholds, Option<guard_adapters::onnx::ModelCard>)> {
    if let Some(t) = given
        && !(t.is_finite() && (0.0..=1.0).contains(&t))
    {
        bail!("--threshold {t}: expected 0..=1");
    }
    let card = read_card(model)?;
    let t = match (given, &card) {
        (Some(t), _) => Thresholds::one(t),
        (None, Some(c)) => c.thresholds(),
        (None, None) => Thresholds::one(fallback),
    };
    Ok((t, card))
}

/// Image files named or inside named folders, sorted, PNG and JPEG only.
pub fn image_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v = Vec::new();
            walk(p, &mut v)?;
            v.sort();
            out.extend(v);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            bail!("{}: no such file or folder", p.display());
        }
    }
    if out.is_empty() {
        bail!(
            "no PNG or JPEG images found in {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(out)
}

/// Every image under `dir`, recursively.
pub fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let rd =
        std::fs::read_dir(dir).with_context(|| format!("cannot read folder {}", dir.display()))?;
    for e in rd {
        let p = e
            .with_context(|| format!("cannot read folder {}", dir.display()))?
            .path();
        if p.is_dir() {
            walk(&p, out)?;
        } else if guard_adapters::onnx::image::is_image_path(&p) {
            out.push(p);
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct ImageDetections {
    image: String,
    width: u32,
    height: u32,
    /// The frame's light as the detector read it, when the thresholds
    /// differ by light.
    #[serde(skip_serializing_if = "Option::is_none")]
    light: Option<Light>,
    detections: Vec<Detection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracks: Option<Vec<guard_core::vision::BoxTrack>>,
}

/// Draws detection boxes (green, 2 px) onto an RGB image.
pub fn draw(img: &mut RgbImage, dets: &[Detection]) {
    for d in dets {
        let b = d.bbox_px.map(|v| v.round().max(0.0) as u32);
        let b = [b[0], b[1], b[2].max(b[0]) + 1, b[3].max(b[1]) + 1];
        guard_render::frame::draw_box(&mut img.data, img.width, img.height, b, [40, 255, 40], 2);
    }
}

/// Where `--draw DIR` writes each image: `DIR/STEM.png`. Two inputs with
/// one stem, or an output that is an input, are refused before anything is
/// written.
fn draw_paths(files: &[PathBuf], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let real_dir =
        std::fs::canonicalize(dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let inputs: Vec<PathBuf> = files
        .iter()
        .map(|f| std::fs::canonicalize(f).unwrap_or_else(|_| f.clone()))
        .collect();
    let mut seen: BTreeMap<PathBuf, &Path> = BTreeMap::new();
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let name = format!(
            "{}.png",
            f.file_stem().unwrap_or_default().to_string_lossy()
        );
        let target = real_dir.join(&name);
        if inputs.contains(&target) {
            bail!(
                "--draw {}: {} would be drawn over the input image {}; draw into another folder",
                dir.display(),
                f.display(),
                target.display()
            );
        }
        if let Some(other) = seen.insert(target.clone(), f) {
            bail!(
                "--draw {}: {} and {} would both be drawn to {name}; rename one or draw them in separate runs",
                dir.display(),
                other.display(),
                f.display()
            );
        }
        out.push(dir.join(name));
    }
    Ok(out)
}

/// Runs `guard detect`.
pub fn run(a: DetectArgs) -> Result<()> {
    let (threshold, _) = thresholds(&a.model, a.threshold, 0.25)?;
    let files = image_files(&a.images)?;
    let drawn = match &a.draw {
        Some(d) => Some(draw_paths(&files, d)?),
        None => None,
    };
    let mut det = load(&a.model, a.threads, threshold, tiling(&a.model, a.tile)?)?;
    let mut out = Vec::with_capacity(files.len());
    let mut tracker = guard_core::vision::IouTracker::new(guard_core::vision::IouTrackerConfig {
        // The detector already held each frame to its light's threshold.
        min_confidence: threshold.lowest(),
        ..Default::default()
    });
    for (i, f) in files.iter().enumerate() {
        let mut img = RgbImage::read(f)?;
        let (dets, light) = det
            .detect_in_light(&img)
            .with_context(|| format!("detecting in {}", f.display()))?;
        if let Some(png) = drawn.as_ref().map(|d| &d[i]) {
            draw(&mut img, &dets);
            guard_render::frame::write_png(png, img.width, img.height, 3, &img.data)?;
        }
        let tracks = a.track.then(|| {
            tracker.update(&dets);
            tracker.tracks().to_vec()
        });
        out.push(ImageDetections {
            image: f.display().to_string(),
            width: img.width,
            height: img.height,
            light,
            detections: dets,
            tracks,
        });
    }
    let text = serde_json::to_string_pretty(&out)?;
    // A closed pipe (`| head`) is not an error worth a panic.
    let mut stdout = std::io::stdout().lock();
    match writeln!(stdout, "{text}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(e.into()),
        _ => {}
    }
    eprintln!(
        "{} image(s), {} detection(s) at confidence >= {threshold} (model {})",
        out.len(),
        out.iter().map(|o| o.detections.len()).sum::<usize>(),
        a.model.display()
    );
    Ok(())
}
