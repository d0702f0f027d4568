//! `guard eval`: the detector on a labelled dataset (GUARD's renders or any
//! YOLO-format set, e.g. a Roboflow export), scored with the paper's
//! metrics; with `--calibrate`, the twin's sensing table rewritten from the
//! result.
//!
//! The arithmetic is the core's (`guard_core::vision::metrics`); this file
//! reads the dataset, runs the detector and writes JSON, SVG and TOML.

use crate::detect_cmd::{TileArg, load, parse_tile, thresholds, tiling, walk};
use crate::svg::line_chart;
use anyhow::{Context, Result, bail};
use clap::Args;
use guard_adapters::onnx::{Light, RgbImage, Thresholds, light_of};
use guard_core::vision::DEER_CLASS;
use guard_core::vision::metrics::{Scored, Truth, at_threshold, evaluate};
use guard_core::vision::nms::area;
use guard_twin::scenario::{LightRow, SensingTable};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The model (ONNX).
    #[arg(long)]
    model: PathBuf,
    /// The dataset folder (YOLO layout: images/... and labels/...; a COCO
    /// annotations.json beside them adds ignore flags, light and range).
    #[arg(long)]
    data: PathBuf,
    /// Only images under a folder of this name (e.g. val, valid, test).
    #[arg(long)]
    split: Option<String>,
    /// Label class that is deer in the dataset.
    #[arg(long, default_value_t = 0)]
    class: u32,
    /// The model's output class that is deer (GUARD's models: 0).
    #[arg(long, default_value_t = DEER_CLASS)]
    model_class: u32,
    /// ONNX Runtime threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Sliced inference: `card` (the model card's tiling, if any), `none`,
    /// or tiles of PX frame pixels (`PX` or `PX:OVERLAP`).
    #[arg(long, default_value = "card", value_parser = parse_tile)]
    tile: TileArg,
    /// Where to write eval.json and the curves.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    /// Also rewrite the twin's sensing table from this evaluation.
    #[arg(long)]
    calibrate: bool,
    /// The sensing table to write with --calibrate.
    #[arg(long, default_value = "fixtures/sensing/detection.toml")]
    sensing: PathBuf,
    /// Threshold for --calibrate and the by-size and by-light recall, for
    /// every frame; the model card's when not given (its night one for the
    /// frames the detector reads as greyscale infrared, if it has one),
    /// else the evaluation's F1-optimal one.
    #[arg(long)]
    threshold: Option<f64>,
}

/// One labelled image.
struct Item {
    path: PathBuf,
    /// A YOLO label file still to read (it needs the image's size, known
    /// once the image is decoded for detection).
    yolo_label: Option<PathBuf>,
    truths: Vec<Truth>,
    /// Distance to each truth, metres, when the dataset says.
    distance_m: Vec<Option<f64>>,
    light: Option<String>,
    /// The light the detector reads in the image's pixels, which picks
    /// its threshold (set once the image is read).
    read_as: Light,
}

fn label_path(img: &Path) -> Option<PathBuf> {
    let comps: Vec<_> = img.components().collect();
    let k = comps.iter().rposition(|c| c.as_os_str() == "images")?;
    let mut p = PathBuf::new();
    for (i, c) in comps.iter().enumerate() {
        p.push(if i == k {
            std::ffi::OsStr::new("labels")
        } else {
            c.as_os_str()
        });
    }
    Some(p.with_extension("txt"))
}

/// The label file's boxes of `class`; `None` when there is no label file.
fn read_yolo(label: &Path, w: f64, h: f64, class: u32) -> Result<Option<Vec<Truth>>> {
    if !label.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(label)
        .with_context(|| format!("cannot read {}", label.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let v: Vec<&str> = line.split_whitespace().collect();
        if v.is_empty() {
            continue;
        }
        let nums: Vec<f64> = v
            .iter()
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}:{}: not numbers: '{line}'", label.display(), n + 1))?;
        if nums.len() < 5 || nums.len().is_multiple_of(2) {
            bail!(
                "{}:{}: expected 'class cx cy w h' or a polygon, got '{line}'",
                label.display(),
                n + 1
            );
        }
        if nums[0] != f64::from(class) {
            continue;
        }
        let b = if nums.len() == 5 {
            let (cx, cy, bw, bh) = (nums[1] * w, nums[2] * h, nums[3] * w, nums[4] * h);
            [cx - bw / 2.0, cy - bh / 2.0, cx + bw / 2.0, cy + bh / 2.0]
        } else {
            // A segmentation polygon: its bounding box.
            let xs = nums[1..].iter().step_by(2).map(|x| x * w);
            let ys = nums[2..].iter().step_by(2).map(|y| y * h);
            let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
            let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
            [x0, y0, x1, y1]
        };
        if b.iter().any(|v| !v.is_finite()) || nums[1..].iter().any(|v| !(-0.01..=1.01).contains(v))
        {
            bail!(
                "{}:{}: coordinates must be normalised to 0..1: '{line}'",
                label.display(),
                n + 1
            );
        }
        out.push(Truth {
            bbox_px: b,
            ignore: false,
        });
    }
    Ok(Some(out))
}

/// Reads the COCO file GUARD's renderer writes (or any COCO with
/// `file_name`s relative to the dataset folder).
fn read_coco(dir: &Path, class: u32) -> Result<Option<BTreeMap<PathBuf, Item>>> {
    let p = dir.join("annotations.json");
    if !p.is_file() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", p.display()))?;
    let mut by_id = BTreeMap::new();
    // A missing or non-array list reads as empty.
    let list = |key: &str| v[key].as_array().map(Vec::as_slice).unwrap_or(&[]);
    for (k, img) in list("images").iter().enumerate() {
        let (Some(id), Some(name)) = (img["id"].as_u64(), img["file_name"].as_str()) else {
            bail!("{}: images[{k}] has no id or file_name", p.display());
        };
        by_id.insert(
            id,
            Item {
                path: dir.join(name),
                yolo_label: None,
                truths: Vec::new(),
                distance_m: Vec::new(),
                light: img["light"].as_str().map(str::to_string),
                read_as: Light::Day,
            },
        );
    }
    // COCO category ids are 1-based in GUARD's files: class 0 is id 1.
    for (k, a) in list("annotations").iter().enumerate() {
        if a["category_id"].as_u64() != Some(u64::from(class) + 1) {
            continue;
        }
        let Some(item) = a["image_id"].as_u64().and_then(|i| by_id.get_mut(&i)) else {
            bail!(
                "{}: annotations[{k}] is of image_id {}, which is not in images",
                p.display(),
                a["image_id"]
            );
        };
        let b: Vec<f64> = a["bbox"]
            .as_array()
            .map(|x| x.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        if b.len() != 4 {
            bail!(
                "{}: annotations[{k}] has no 4-number bbox: {}",
                p.display(),
                a["bbox"]
            );
        }
        let ignore = a["ignore"].as_bool().unwrap_or(false) || a["iscrowd"].as_u64() == Some(1);
        item.truths.push(Truth {
            bbox_px: [b[0], b[1], b[0] + b[2], b[1] + b[3]],
            ignore,
        });
        item.distance_m.push(a["distance_m"].as_f64());
    }
    Ok(Some(
        by_id.into_values().map(|i| (i.path.clone(), i)).collect(),
    ))
}

/// Whether a folder named `name` is on the path of `p` below the dataset
/// folder `data` (the folders above it do not count).
fn under_folder(data: &Path, p: &Path, name: &str) -> bool {
    p.strip_prefix(data)
        .unwrap_or(p)
        .components()
        .any(|c| c.as_os_str() == name)
}

fn load_items(a: &EvalArgs) -> Result<Vec<Item>> {
    if !a.data.is_dir() {
        bail!("--data {}: no such folder", a.data.display());
    }
    let coco = read_coco(&a.data, a.class)?;
    let mut files = Vec::new();
    walk(&a.data, &mut files)?;
    files.retain(|f| {
        under_folder(&a.data, f, "images")
            && a.split.as_ref().is_none_or(|s| under_folder(&a.data, f, s))
    });
    files.sort();
    if files.is_empty() {
        bail!(
            "--data {}: no images under an images/ folder{}",
            a.data.display(),
            a.split
                .as_ref()
                .map(|s| format!(" in split '{s}'"))
                .unwrap_or_default()
        );
    }
    let mut out = Vec::with_capacity(files.len());
    let mut not_in_coco = 0usize;
    for f in files {
        if let Some(item) = coco.as_ref().and_then(|c| c.get(&f)) {
            out.push(Item {
                path: f,
                yolo_label: None,
                truths: item.truths.clone(),
                distance_m: item.distance_m.clone(),
                light: item.light.clone(),
                read_as: Light::Day,
            });
            continue;
        }
        not_in_coco += usize::from(coco.is_some());
        out.push(Item {
            yolo_label: label_path(&f),
            path: f,
            truths: Vec::new(),
            distance_m: Vec::new(),
            light: None,
            read_as: Light::Day,
        });
    }
    if not_in_coco > 0 {
        eprintln!(
            "warning: {not_in_coco} of {} images are not in {}; their YOLO label files are used",
            out.len(),
            a.data.join("annotations.json").display()
        );
    }
    Ok(out)
}

#[derive(Serialize)]
struct Group {
    name: String,
    deer: usize,
    recall: f64,
}

#[derive(Serialize)]
struct Report<'a> {
    model: String,
    /// Side of the model's square input, pixels: one set of weights
    /// exported at two sizes scores differently.
    input_px: usize,
    /// The tiles the frames were cut into (sliced inference), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    tiling: Option<guard_core::vision::tiles::Tiling>,
    /// Model runs per image (the whole frame and the tiles), mean.
    views_per_image: f64,
    data: String,
    split: Option<String>,
    #[serde(flatten)]
    eval: &'a guard_core::vision::metrics::Evaluation,
    /// The threshold of colour frames (of every frame when there is no
    /// night one).
    threshold_used: f64,
    /// The threshold of the frames read as greyscale infrared, when it is
    /// not `threshold_used`.
    #[serde(skip_serializing_if = "Option::is_none")]
    night_threshold_used: Option<f64>,
    /// Images the detector reads as greyscale infrared night frames.
    images_read_as_night: usize,
    /// Images whose light the dataset gives as night but the detector
    /// reads as colour, or the other way round (dusk counts as colour).
    light_disagreements: usize,
    recall_by_size: Vec<Group>,
    recall_by_light: Vec<Group>,
    /// False positives per image without deer, each at its light's
    /// threshold.
    false_positives_per_empty_image: Option<f64>,
    /// The same at confidence 0.01, 0.02 ... 0.99: `[confidence, false
    /// positives per image without deer]` (empty when every image has deer).
    false_positives_per_empty_image_curve: Vec<[f64; 2]>,
    /// Each light scored on its own (the images a dataset marks with it).
    by_light: Vec<LightScore>,
    mean_ms_per_image: f64,
    mean_inference_ms: f64,
}

/// One light's images scored on their own.
#[derive(Serialize)]
struct LightScore {
    light: String,
    images: usize,
    /// Of them, images with no deer that counts.
    empty_images: usize,
    /// Of them, images the detector reads as greyscale infrared.
    read_as_night: usize,
    /// The threshold of this light (night's for `night`, the colour one
    /// for any other); an image the detector reads otherwise gets the
    /// other light's.
    threshold: f64,
    deer: usize,
    /// `None` when these images hold no deer.
    map50: Option<f64>,
    map50_95: Option<f64>,
    recall_at_threshold: Option<f64>,
    /// False positives per image without deer, each at its light's
    /// threshold.
    false_positives_per_empty_image: Option<f64>,
    /// These images' false positives per image without deer at confidence
    /// 0.01 ... 0.99, as the whole set's (for choosing a threshold per
    /// light).
    false_positives_per_empty_image_curve: Vec<[f64; 2]>,
}

/// Images with no deer that counts (ignored ones aside).
fn is_empty(s: &Scored) -> bool {
    s.truths.iter().all(|t| t.ignore)
}

/// False positives per image without deer, each image at its threshold;
/// `None` when every image has deer.
fn fp_per_empty(scored: &[(&Scored, f64)]) -> Option<f64> {
    let empty: Vec<_> = scored.iter().filter(|(s, _)| is_empty(s)).collect();
    (!empty.is_empty()).then(|| {
        empty
            .iter()
            .map(|(s, thr)| at_threshold(s, *thr).false_positives)
            .sum::<usize>() as f64
            / empty.len() as f64
    })
}

/// False positives per image without deer at confidence 0.01 ... 0.99.
fn fp_curve(scored: &[(&Scored, f64)]) -> Vec<[f64; 2]> {
    (1..100)
        .filter_map(|k| {
            let t = f64::from(k) / 100.0;
            let at_t: Vec<(&Scored, f64)> = scored.iter().map(|(s, _)| (*s, t)).collect();
            fp_per_empty(&at_t).map(|fp| [t, fp])
        })
        .collect()
}

/// For each image, whether each truth is found at the image's threshold.
fn found_at(scored: &[(&Scored, f64)]) -> Vec<Vec<Option<bool>>> {
    scored
        .iter()
        .map(|(s, thr)| at_threshold(s, *thr).found)
        .collect()
}

/// Each light of `items` scored on its own, each image at its threshold.
fn by_light(items: &[Item], scored: &[(&Scored, f64)], thr: Thresholds) -> Vec<LightScore> {
    let mut lights: Vec<&str> = items.iter().filter_map(|i| i.light.as_deref()).collect();
    lights.sort_unstable();
    lights.dedup();
    lights
        .into_iter()
        .map(|light| {
            let (mine, part): (Vec<&Item>, Vec<(&Scored, f64)>) = items
                .iter()
                .zip(scored)
                .filter(|(i, _)| i.light.as_deref() == Some(light))
                .unzip();
            let owned: Vec<Scored> = part.iter().map(|(s, _)| (*s).clone()).collect();
            let e = evaluate(&owned);
            let hits: Vec<bool> = found_at(&part).into_iter().flatten().flatten().collect();
            let has_deer = e.positives > 0;
            LightScore {
                light: light.to_string(),
                images: part.len(),
                empty_images: part.iter().filter(|(s, _)| is_empty(s)).count(),
                read_as_night: mine.iter().filter(|i| i.read_as == Light::Night).count(),
                threshold: thr.of(if light == "night" {
                    Light::Night
                } else {
                    Light::Day
                }),
                deer: e.positives,
                map50: has_deer.then_some(e.map50),
                map50_95: has_deer.then_some(e.map50_95),
                recall_at_threshold: has_deer
                    .then(|| hits.iter().filter(|h| **h).count() as f64 / hits.len().max(1) as f64),
                false_positives_per_empty_image: fp_per_empty(&part),
                false_positives_per_empty_image_curve: fp_curve(&part),
            }
        })
        .collect()
}

fn groups(
    items: &[Item],
    hits: &[Vec<Option<bool>>],
    key: impl Fn(&Item, usize) -> Option<String>,
) -> Vec<Group> {
    let mut m: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for (item, h) in items.iter().zip(hits) {
        for (k, hit) in h.iter().enumerate() {
            let (Some(hit), Some(name)) = (hit, key(item, k)) else {
                continue;
            };
            let e = m.entry(name).or_default();
            e.0 += 1;
            e.1 += usize::from(*hit);
        }
    }
    m.into_iter()
        .map(|(name, (n, h))| Group {
            name,
            deer: n,
            recall: h as f64 / n.max(1) as f64,
        })
        .collect()
}

fn size_bin(t: &Truth) -> String {
    let s = area(&t.bbox_px).sqrt();
    match s {
        s if s < 16.0 => "a: under 16 px".into(),
        s if s < 32.0 => "b: 16-32 px".into(),
        s if s < 64.0 => "c: 32-64 px".into(),
        _ => "d: 64 px and over".into(),
    }
}

/// Runs `guard eval`.
pub fn run(a: EvalArgs) -> Result<()> {
    if let Some(t) = a.threshold
        && !(t.is_finite() && (0.0..=1.0).contains(&t))
    {
        bail!("--threshold {t}: expected 0..=1");
    }
    let mut items = load_items(&a)?;
    // Score everything down to 0.001, as Ultralytics' own validation does.
    let tiles = tiling(&a.model, a.tile)?;
    let mut det = load(&a.model, a.threads, Thresholds::one(0.001), tiles)?;
    let started = std::time::Instant::now();
    let mut inference = 0.0;
    let mut scored = Vec::with_capacity(items.len());
    let n = items.len();
    let mut unlabelled = 0usize;
    let mut views = 0usize;
    for (i, item) in items.iter_mut().enumerate() {
        let img = RgbImage::read(&item.path)?;
        views += det.views(img.width, img.height).len();
        if let Some(l) = item.yolo_label.take() {
            let truths = read_yolo(&l, f64::from(img.width), f64::from(img.height), a.class)?;
            unlabelled += usize::from(truths.is_none());
            item.truths = truths.unwrap_or_default();
            item.distance_m = vec![None; item.truths.len()];
        }
        item.read_as = light_of(&img);
        let (dets, t) = det
            .detect_timed(&img)
            .with_context(|| format!("detecting in {}", item.path.display()))?;
        inference += t.inference.as_secs_f64();
        scored.push(Scored {
            truths: item.truths.clone(),
            detections: dets
                .into_iter()
                .filter(|d| d.class == a.model_class)
                .collect(),
        });
        if (i + 1) % 20 == 0 || i + 1 == n {
            eprint!("\r{}/{n} images", i + 1);
        }
    }
    eprintln!();
    if unlabelled > 0 {
        eprintln!(
            "note: {unlabelled} of {n} images have no label file; they count as images without deer"
        );
    }
    let wall = started.elapsed().as_secs_f64();
    let e = evaluate(&scored);
    if e.positives == 0 {
        bail!(
            "--data {}: no deer labelled with class {} in {n} images (labels/ beside images/, or annotations.json with category_id {}); nothing to score",
            a.data.display(),
            a.class,
            a.class + 1
        );
    }
    // The deployed thresholds: given, else the model card's, else this
    // evaluation's F1-optimal one; each image at its light's, as the
    // detector reads it.
    let (thr, card) = thresholds(&a.model, a.threshold, e.best_threshold)?;
    let at: Vec<(&Scored, f64)> = scored
        .iter()
        .zip(&items)
        .map(|(s, i)| (s, thr.of(i.read_as)))
        .collect();
    let hits = found_at(&at);
    let by_size = groups(&items, &hits, |it, k| Some(size_bin(&it.truths[k])));
    let recall_light = groups(&items, &hits, |it, _| it.light.clone());
    let fp_empty = fp_per_empty(&at);
    let lights = by_light(&items, &at, thr);
    let disagree = items
        .iter()
        .filter(|i| {
            i.light
                .as_deref()
                .is_some_and(|l| (l == "night") != (i.read_as == Light::Night))
        })
        .count();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let report = Report {
        model: a.model.display().to_string(),
        input_px: det.input_side(),
        tiling: det.config().tiling,
        views_per_image: views as f64 / items.len().max(1) as f64,
        data: a.data.display().to_string(),
        split: a.split.clone(),
        eval: &e,
        threshold_used: thr.day,
        night_threshold_used: (!thr.is_one()).then_some(thr.night),
        images_read_as_night: items.iter().filter(|i| i.read_as == Light::Night).count(),
        light_disagreements: disagree,
        recall_by_size: by_size,
        recall_by_light: recall_light,
        false_positives_per_empty_image: fp_empty,
        false_positives_per_empty_image_curve: fp_curve(&at),
        by_light: lights,
        mean_ms_per_image: wall * 1e3 / items.len() as f64,
        mean_inference_ms: inference * 1e3 / items.len() as f64,
    };
    crate::files::write_file(
        &a.out.join("eval.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    write_curves(&a.out, &e)?;
    println!(
        "{} images, {} deer: mAP@0.5 {:.3}, mAP@0.5:0.95 {:.3}, best F1 {:.3} at confidence {:.3} (precision {:.3}, recall {:.3}), max recall {:.3}, {:.3} false positives per image; written to {}",
        e.images,
        e.positives,
        e.map50,
        e.map50_95,
        e.best_f1,
        e.best_threshold,
        e.precision_at_best,
        e.recall_at_best,
        e.max_recall,
        e.false_positives_per_image,
        a.out.display()
    );
    if let Some(fp) = report.false_positives_per_empty_image {
        println!("at confidence {thr}: {fp:.3} false positives per image without deer");
    }
    for l in &report.by_light {
        let num = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        println!(
            "  {}: {} images ({} without deer, {} read as infrared), {} deer: mAP@0.5 {}, recall {} and {} false positives per image without deer at {:.3}",
            l.light,
            l.images,
            l.empty_images,
            l.read_as_night,
            l.deer,
            num(l.map50),
            num(l.recall_at_threshold),
            num(l.false_positives_per_empty_image),
            l.threshold,
        );
    }
    if disagree > 0 {
        println!(
            "note: the detector reads the light of {disagree} image(s) otherwise than the dataset gives it (night against day or dusk); each was held to the threshold of the light it read"
        );
    }
    if card.is_none() {
        eprintln!(
            "note: {} has no model card; `guard detect` uses 0.25 unless given --threshold {:.3}",
            a.model.display(),
            e.best_threshold
        );
    }
    if a.calibrate {
        calibrate(&a, &items, &at, thr)?;
    }
    Ok(())
}

fn write_curves(out: &Path, e: &guard_core::vision::metrics::Evaluation) -> Result<()> {
    let c = &e.curve50;
    let ticks: Vec<(f64, String)> = (0..=10)
        .map(|k| (k as f64 / 10.0, format!("{:.1}", k as f64 / 10.0)))
        .collect();
    let pr: Vec<(f64, f64)> = c
        .recall
        .iter()
        .zip(&c.precision)
        .map(|(r, p)| (*r, *p))
        .collect();
    let pr_svg = line_chart(
        &format!("Precision against recall, IoU 0.5 (AP {:.3})", e.map50),
        "precision (x: recall)",
        &ticks,
        &[("deer".to_string(), pr)],
        Some((0.0, 1.0)),
    );
    crate::files::write_file(&out.join("pr.svg"), &pr_svg)?;
    let f1: Vec<(f64, f64)> = c
        .confidence
        .iter()
        .zip(&c.f1)
        .map(|(x, y)| (*x, *y))
        .collect();
    let f1_svg = line_chart(
        &format!(
            "F1 against confidence (best {:.3} at {:.3})",
            e.best_f1, e.best_threshold
        ),
        "F1 (x: confidence)",
        &ticks,
        &[("deer".to_string(), f1)],
        Some((0.0, 1.0)),
    );
    crate::files::write_file(&out.join("f1.svg"), &f1_svg)?;
    let rc: Vec<(f64, f64)> = c
        .confidence
        .iter()
        .zip(&c.recall)
        .map(|(x, y)| (*x, *y))
        .collect();
    let rc_svg = line_chart(
        &format!("Recall against confidence (max {:.3})", e.max_recall),
        "recall (x: confidence)",
        &ticks,
        &[("deer".to_string(), rc)],
        Some((0.0, 1.0)),
    );
    crate::files::write_file(&out.join("recall.svg"), &rc_svg)
}

/// Rewrites the twin's sensing table: per light, the share of deer in view
/// (ignored ones included: the twin's deer are all the deer in the image)
/// found at the threshold, by range bin; and the share of frames with a
/// false positive (the twin draws at most one a frame).
fn calibrate(
    a: &EvalArgs,
    items: &[Item],
    scored: &[(&Scored, f64)],
    thr: Thresholds,
) -> Result<()> {
    if items.iter().all(|i| i.light.is_none())
        || items
            .iter()
            .all(|i| i.distance_m.iter().all(Option::is_none))
    {
        bail!(
            "--calibrate needs a dataset rendered by `guard render dataset` (its annotations.json gives each image's light and each deer's range); {} has none",
            a.data.display()
        );
    }
    // The range bins of the table being replaced (the built-in's for a new file).
    let old = if a.sensing.exists() {
        SensingTable::parse(
            &std::fs::read_to_string(&a.sensing)
                .with_context(|| format!("cannot read {}", a.sensing.display()))?,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.sensing.display()))?
    } else {
        SensingTable::default()
    };
    // Every deer counts here, so match with none ignored.
    let all: Vec<(Scored, f64)> = scored
        .iter()
        .map(|(s, image_thr)| {
            (
                Scored {
                    truths: s
                        .truths
                        .iter()
                        .map(|t| Truth {
                            ignore: false,
                            ..*t
                        })
                        .collect(),
                    detections: s.detections.clone(),
                },
                *image_thr,
            )
        })
        .collect();
    let at: Vec<_> = all.iter().map(|(s, t)| at_threshold(s, *t)).collect();
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    for (light, old_row) in [
        ("day", &old.day),
        ("dusk", &old.dusk),
        ("night", &old.night),
    ] {
        let bins = &old_row.range_m;
        let mut n = vec![0usize; bins.len()];
        let mut h = vec![0usize; bins.len()];
        let (mut frames, mut fps) = (0usize, 0usize);
        for (item, at) in items.iter().zip(&at) {
            if item.light.as_deref() != Some(light) {
                continue;
            }
            frames += 1;
            for (k, hit) in at.found.iter().enumerate() {
                let (Some(hit), Some(d)) = (hit, item.distance_m[k]) else {
                    continue;
                };
                if let Some(b) = bins.iter().position(|r| d <= *r) {
                    n[b] += 1;
                    h[b] += usize::from(*hit);
                }
            }
            // The twin draws at most one false positive a frame: its rate is
            // the share of frames with any.
            fps += usize::from(at.false_positives > 0);
        }
        if frames == 0 {
            bail!("--calibrate: no {light} images in {}", a.data.display());
        }
        // A bin with fewer than 5 deer takes the value of the nearest bin
        // that has enough (the nearer-range one on a tie).
        let filled: Vec<usize> = (0..bins.len()).filter(|&b| n[b] >= 5).collect();
        if filled.is_empty() {
            bail!(
                "--calibrate: {light} images in {} have fewer than 5 deer in every range bin ({n:?}); render more",
                a.data.display()
            );
        }
        let p: Vec<f64> = (0..bins.len())
            .map(|b| {
                let src = filled
                    .iter()
                    .copied()
                    .min_by_key(|&f| (f.abs_diff(b), f > b));
                let v = src.map_or(0.0, |f| h[f] as f64 / n[f] as f64);
                (v * 1000.0).round() / 1000.0
            })
            .collect();
        lines.push(format!("# {light}: {frames} frames; deer per bin {:?}", n));
        rows.push(LightRow {
            range_m: bins.clone(),
            p_detect: p,
            false_positives_per_frame: ((fps as f64 / frames as f64) * 10_000.0).round() / 10_000.0,
        });
    }
    let mut it = rows.into_iter();
    let (Some(day), Some(dusk), Some(night)) = (it.next(), it.next(), it.next()) else {
        bail!("internal: three lights expected");
    };
    let table = SensingTable { day, dusk, night };
    let body = toml::to_string(&table).context("cannot write the table as TOML")?;
    let text = format!(
        "# GUARD twin sensing table: per camera frame, the probability that a deer\n\
         # inside the image is detected with confidence >= {thr}, by range from\n\
         # the camera, and the share of frames with a false positive, by light.\n\
         # CALIBRATED by `guard eval --calibrate` with model {} on {}\n\
         # ({} images; every deer in view counts, however small or hidden).\n\
         # `range_m[i]` is the upper end of bin i; beyond the last bin p = 0.\n{}\n\n{body}",
        a.model.display(),
        a.data.display(),
        items.len(),
        lines.join("\n")
    );
    SensingTable::parse(&text)
        .map_err(|e| anyhow::anyhow!("the calibrated table does not parse: {e}"))?;
    crate::files::write_file(&a.sensing, &text)?;
    println!("sensing table written to {}", a.sensing.display());
    Ok(())
}
