//! `guard replay --twin`: a twin night with the camera in the loop. The
//! frames the drone's camera would take are rendered (`guard-render`) and
//! run through the ONNX detector, whose boxes go to the tracker, the
//! ground filter and the core in place of the twin's sensing table. Only
//! frames that need it are drawn: those with a deer in view, and the empty
//! frames on which the table would have drawn a false positive.
//!
//! It writes what the drone saw as Motion JPEG (boxes drawn, a bar that
//! turns red while the drone deters), the night's event log, and a report
//! beside the same night run with the sensing table (same seed, same
//! window): incursions detected, time to deter, false confirmations.

use crate::files::write_file;
use anyhow::{Context, Result, bail};
use guard_core::farm::Farm;
use guard_core::time::{Date, Duration};
use guard_core::vision::Detection;
use guard_render::{Renderer, Style};
use guard_twin::{RunConfig, World};
use serde_json::json;
use std::cell::{Cell, RefCell};
use std::io::Write;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::Instant;

/// What `guard replay --twin` was asked.
pub struct ClosedLoopArgs {
    /// The evening.
    pub date: Date,
    /// Seed.
    pub seed: u64,
    /// Scenario file.
    pub scenario: Option<PathBuf>,
    /// Hours of the night from dusk.
    pub window_h: f64,
    /// The detector.
    pub model: PathBuf,
    /// Output folder.
    pub out: PathBuf,
}

/// Two frames kept as stills (JPEG): the first with a box, and the first
/// with a box while the drone deters.
type Stills = (Option<Vec<u8>>, Option<Vec<u8>>);

/// A night's figures, for the side-by-side report.
fn figures(o: &guard_twin::world::Outcome, wall_s: f64, sim_s: f64) -> serde_json::Value {
    let mut ttd = o.time_to_deter_s.clone();
    ttd.sort_by(f64::total_cmp);
    json!({
        "incursions": o.incursions.len(),
        "incursions_detected": o.incursions.iter().filter(|i| i.detected).count(),
        "deterrence_flights": o.nights.iter().map(|n| n.deterrence_flights).sum::<u32>(),
        "false_confirmations": o.nights.iter().map(|n| n.false_confirmations).sum::<u32>(),
        "deer_deterred": ttd.len(),
        "median_time_to_deter_s": ttd.get(ttd.len() / 2),
        "event_log_sha256": o.log_sha256,
        "wall_s": wall_s,
        "sim_over_wall": sim_s / wall_s.max(1e-9),
    })
}

/// Draws a box outline into an RGB frame.
fn draw_box(rgb: &mut [u8], w: u32, h: u32, b: [f64; 4], c: [u8; 3]) {
    let (w, h) = (w as i64, h as i64);
    let x0 = (b[0] as i64).clamp(0, w - 1);
    let y0 = (b[1] as i64).clamp(0, h - 1);
    let x1 = (b[2] as i64).clamp(0, w - 1);
    let y1 = (b[3] as i64).clamp(0, h - 1);
    let mut put = |x: i64, y: i64| {
        let k = ((y * w + x) * 3) as usize;
        rgb[k..k + 3].copy_from_slice(&c);
    };
    for t in 0..2 {
        for x in x0..=x1 {
            put(x, (y0 + t).min(h - 1));
            put(x, (y1 - t).max(0));
        }
        for y in y0..=y1 {
            put((x0 + t).min(w - 1), y);
            put((x1 - t).max(0), y);
        }
    }
}

/// Copies the square around box `b`, magnified four times, into the
/// frame's bottom-right corner, framed in white.
fn inset(rgb: &mut [u8], w: u32, h: u32, b: [f64; 4]) {
    const SRC: i64 = 40;
    const ZOOM: i64 = 4;
    let (w, h) = (i64::from(w), i64::from(h));
    let side = SRC * ZOOM;
    if w < side + 8 || h < side + 8 {
        return;
    }
    let cx = ((b[0] + b[2]) / 2.0) as i64;
    let cy = ((b[1] + b[3]) / 2.0) as i64;
    let x0 = (cx - SRC / 2).clamp(0, w - SRC);
    let y0 = (cy - SRC / 2).clamp(0, h - SRC);
    let src: Vec<u8> = rgb.to_vec();
    let (ox, oy) = (w - side - 4, h - side - 4);
    for y in -2..side + 2 {
        for x in -2..side + 2 {
            let k = (((oy + y) * w + ox + x) * 3) as usize;
            if x < 0 || y < 0 || x >= side || y >= side {
                rgb[k..k + 3].copy_from_slice(&[255, 255, 255]);
                continue;
            }
            let s = (((y0 + y / ZOOM) * w + x0 + x / ZOOM) * 3) as usize;
            rgb[k..k + 3].copy_from_slice(&src[s..s + 3]);
        }
    }
}

/// Run `guard replay --twin`.
pub fn run(farm: &Farm, a: &ClosedLoopArgs) -> Result<()> {
    if !(a.window_h.is_finite() && a.window_h > 0.0 && a.window_h <= 24.0) {
        bail!("--window-h {}: expected (0, 24] hours", a.window_h);
    }
    let (sc, weather) = crate::season_cmd::read_scenario(a.scenario.as_deref())?;
    if weather.is_some() {
        bail!(
            "guard replay --twin runs the scenario's seeded weather; a weather.csv is not supported here"
        );
    }
    let plan = guard_core::plan::plan(farm, &sc.plan).context("planning the farm")?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create folder {}", a.out.display()))?;
    let cfg = RunConfig {
        from: a.date,
        to: a.date,
        seed: a.seed,
        with_drones: true,
        trace_night: None,
        keep_log: true,
        record_missions: false,
    };
    // Runs a world from noon to dusk + the window; gives its outcome,
    // wall seconds and virtual seconds.
    let window = Duration::from_secs_f64(a.window_h * 3600.0);
    let night_of = |mut w: World, on_step: &mut dyn FnMut(&mut World)| {
        let mut t = w.now();
        while w.patrol_window().is_none() && w.run_until(t + Duration::from_secs(3600)) {
            t = t + Duration::from_secs(3600);
        }
        let (dusk, _) = w.patrol_window().unwrap_or((t, t));
        let end = dusk + window;
        // Timed from dusk: the day before is skipped.
        w.run_until(dusk);
        on_step(&mut w);
        let t0 = Instant::now();
        let start = w.now();
        let mut t = w.now();
        while t < end {
            t = (t + Duration::from_secs(1)).min(end);
            if !w.run_until(t) {
                break;
            }
            on_step(&mut w);
        }
        on_step(&mut w);
        let sim_s = w.now().since(start).as_secs_f64();
        (w.into_outcome(), t0.elapsed().as_secs_f64(), sim_s)
    };
    eprintln!("replay: the night with the sensing table");
    let table = World::new(farm, &plan, &sc, cfg.clone()).map_err(anyhow::Error::msg)?;
    let (table_out, table_wall, table_sim) = night_of(table, &mut |_| {});

    let intr = sc.mission.camera;
    let r = Renderer::new(intr).map_err(|e| anyhow::anyhow!("the renderer cannot start: {e}"))?;
    let scene = r.load_farm(farm, &Style::default());
    let (threshold, _) =
        crate::detect_cmd::thresholds(&a.model, None, sc.mission.confidence_threshold)?;
    let tiles = crate::detect_cmd::tiling(&a.model, crate::detect_cmd::TileArg::Card)?;
    let mut det = crate::detect_cmd::load(&a.model, 2, threshold, tiles)
        .with_context(|| format!("--model {}", a.model.display()))?;
    eprintln!(
        "replay: the night with the camera in the loop: {} (input {} px, threshold {threshold}), {}x{} frames",
        a.model.display(),
        det.input_side(),
        intr.width_px,
        intr.height_px
    );
    let video_path = a.out.join("replay.mjpeg");
    let video = Rc::new(RefCell::new(std::io::BufWriter::new(
        std::fs::File::create(&video_path)
            .with_context(|| format!("cannot write {}", video_path.display()))?,
    )));
    let deterring = Rc::new(Cell::new(false));
    // Frames drawn: with deer in view, empty (false-positive samples);
    // frames with deer in the field but none in view (not drawn); frames
    // written; the first frame with a box, and one while deterring.
    let counts = Rc::new(RefCell::new((0u64, 0u64, 0u64, 0u64)));
    let stills: Rc<RefCell<Stills>> = Default::default();
    let failure: Rc<RefCell<Option<String>>> = Default::default();
    let (vw, cw, dw, sw, fw) = (
        video.clone(),
        counts.clone(),
        deterring.clone(),
        stills.clone(),
        failure.clone(),
    );
    let detect = move |m: &guard_twin::CameraMoment| -> Vec<Detection> {
        if !m.deer.is_empty() && !crate::twin_camera::any_deer_in_view(intr, m) {
            cw.borrow_mut().2 += 1;
            return Vec::new();
        }
        let deer = crate::twin_camera::deer_of(m);
        let light = crate::twin_camera::light_of(m);
        let frame = match r.render(&scene, &deer, &m.pose, &light) {
            Ok(f) => f,
            Err(e) => {
                fw.borrow_mut().get_or_insert(e.to_string());
                return Vec::new();
            }
        };
        let mut img = guard_adapters::onnx::RgbImage {
            width: frame.width,
            height: frame.height,
            data: frame.rgb,
        };
        let found = match det.detect(&img) {
            Ok(d) => d,
            Err(e) => {
                fw.borrow_mut().get_or_insert(e.to_string());
                return Vec::new();
            }
        };
        {
            let mut c = cw.borrow_mut();
            if m.deer.is_empty() {
                c.1 += 1;
            } else {
                c.0 += 1;
            }
        }
        // A four-times inset of the first box, bottom right: a deer a few
        // pixels high is seen for what it is.
        if let Some(d) = found.first() {
            inset(&mut img.data, img.width, img.height, d.bbox_px);
        }
        for d in &found {
            draw_box(
                &mut img.data,
                img.width,
                img.height,
                d.bbox_px,
                [255, 40, 40],
            );
        }
        // The drone's state: a bar, red while it deters, green otherwise.
        let bar = if dw.get() {
            [220, 30, 30]
        } else {
            [40, 170, 80]
        };
        let rows = (img.height / 40).max(4) as usize;
        for px in img.data[..rows * img.width as usize * 3].chunks_mut(3) {
            px.copy_from_slice(&bar);
        }
        let jpeg = match crate::jpeg::encode(img.width, img.height, &img.data) {
            Ok(j) => j,
            Err(e) => {
                fw.borrow_mut().get_or_insert(e);
                return found;
            }
        };
        if let Err(e) = vw.borrow_mut().write_all(&jpeg) {
            fw.borrow_mut().get_or_insert(e.to_string());
        }
        cw.borrow_mut().3 += 1;
        let mut s = sw.borrow_mut();
        if !found.is_empty() {
            if s.0.is_none() {
                s.0 = Some(jpeg.clone());
            }
            if dw.get() && s.1.is_none() {
                s.1 = Some(jpeg);
            }
        }
        found
    };
    // The detector holds each frame to its light's threshold; the camera
    // world's core keeps the lower one, as `guard fly` does, so it never
    // drops what the detector kept. (The table world keeps the scenario's:
    // its sensing table was calibrated at it.)
    let mut camera_sc = sc.clone();
    camera_sc.mission.confidence_threshold = threshold.lowest();
    let world = World::new(farm, &plan, &camera_sc, cfg)
        .map_err(anyhow::Error::msg)?
        .with_camera_detector(detect);
    let log_path = a.out.join("events.jsonl");
    let mut log = std::fs::File::create(&log_path)
        .with_context(|| format!("cannot write {}", log_path.display()))?;
    let mut log_err = None;
    let (loop_out, loop_wall, loop_sim) = night_of(world, &mut |w| {
        // What the mission itself says it is doing, a second behind at most.
        deterring.set(
            w.view()
                .drones
                .iter()
                .any(|d| d.mission.deterring.is_some()),
        );
        if let Err(e) = log.write_all(&w.take_log()) {
            log_err.get_or_insert(e);
        }
    });
    if let Some(e) = log_err {
        bail!("writing {}: {e}", log_path.display());
    }
    if let Some(e) = failure.borrow().as_ref() {
        bail!("a camera frame failed: {e}");
    }
    video
        .borrow_mut()
        .flush()
        .with_context(|| format!("writing {}", video_path.display()))?;
    let (with_deer, empty, out_of_view, written) = *counts.borrow();
    for (name, still) in [
        ("first-detection.jpg", &stills.borrow().0),
        ("deterring.jpg", &stills.borrow().1),
    ] {
        if let Some(j) = still {
            std::fs::write(a.out.join(name), j)
                .with_context(|| format!("cannot write {}", a.out.join(name).display()))?;
        }
    }
    let report = json!({
        "date": a.date.to_string(),
        "seed": a.seed,
        "window_h": a.window_h,
        "model": a.model.display().to_string(),
        "frames_rendered_with_deer_in_view": with_deer,
        "frames_rendered_empty": empty,
        "frames_with_deer_out_of_view_not_rendered": out_of_view,
        "video_frames": written,
        "table": figures(&table_out, table_wall, table_sim),
        "closed_loop": figures(&loop_out, loop_wall, loop_sim),
    });
    write_file(
        &a.out.join("report.json"),
        &(serde_json::to_string_pretty(&report)? + "\n"),
    )?;
    let row = |name: &str, v: &serde_json::Value| {
        println!(
            "{name:<12} {:>10} {:>9} {:>10} {:>14} {:>12} {:>10.0}x",
            format!("{}/{}", v["incursions_detected"], v["incursions"]),
            v["deterrence_flights"].to_string(),
            v["deer_deterred"].to_string(),
            v["median_time_to_deter_s"]
                .as_f64()
                .map_or("-".to_string(), |s| format!("{s:.0} s")),
            v["false_confirmations"].to_string(),
            v["sim_over_wall"].as_f64().unwrap_or(0.0)
        )
    };
    println!(
        "{} seed {}, {} h from dusk: frames drawn {} with deer in view + {} empty (false-positive samples); {} with deer out of view not drawn",
        a.date, a.seed, a.window_h, with_deer, empty, out_of_view
    );
    println!(
        "{:<12} {:>10} {:>9} {:>10} {:>14} {:>12} {:>11}",
        "sensing", "detected", "deter", "deterred", "time to deter", "false conf.", "sim/wall"
    );
    row("table", &report["table"]);
    row("closed loop", &report["closed_loop"]);
    println!(
        "wrote {} ({written} frames, Motion JPEG), {}, {}",
        video_path.display(),
        log_path.display(),
        a.out.join("report.json").display()
    );
    Ok(())
}
