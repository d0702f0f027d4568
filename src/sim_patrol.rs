//! The hardware-in-the-loop twin's patrol camera in pixels (`guard fly
//! --sim-deer SEED --sim-deer-render`): a frame with the twin's deer in
//! view is rendered with `guard-render` from the simulator's true pose and
//! run through the ONNX detector, on its own thread, one frame at a time,
//! so the flight loop never waits on either. A frame is taken when the
//! last one is done, as on a drone whose detector is slower than its
//! camera: the rate is what this machine can draw and detect.
//!
//! The renderer draws no clutter; a frame's clutter false positives come
//! with the job, drawn by the world from the sensing table. Never for a
//! real flight, and the truth is used for drawing alone.

use anyhow::{Context, Result};
use guard_adapters::onnx::{Detector, RgbImage};
use guard_core::camera::Intrinsics;
use guard_core::farm::Farm;
use guard_core::time::Timestamp;
use guard_core::vision::Detection;
use guard_render::{Renderer, Style};
use guard_twin::VisitorView;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};

/// A frame to draw: when it was taken, and what was before the camera.
struct Job {
    taken: Timestamp,
    view: VisitorView,
}

/// A frame drawn and run through the detector.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// When it was taken, mission time.
    pub taken: Timestamp,
    /// The detector's boxes, then the clutter's.
    pub detections: Vec<Detection>,
    /// The detector's boxes among them.
    pub deer_boxes: usize,
    /// Wall milliseconds to draw it and detect.
    pub took_ms: f64,
}

/// The rendering and detecting thread; it ends when this is dropped.
pub struct PatrolRenderer {
    tx: SyncSender<Job>,
    rx: Receiver<Result<Rendered, String>>,
    busy: bool,
    intr: Intrinsics,
}

impl PatrolRenderer {
    /// Starts the renderer for frames of `intr` of `farm` (an error says
    /// why it cannot) with `detector` behind it.
    pub fn spawn(farm: &Farm, intr: Intrinsics, mut detector: Detector) -> Result<PatrolRenderer> {
        let (tx, jobs) = sync_channel::<Job>(1);
        let (done, rx) = sync_channel(1);
        let (ready_tx, ready_rx) = sync_channel(1);
        let farm = farm.clone();
        std::thread::Builder::new()
            .name("sim-patrol".into())
            .spawn(move || {
                let r = match Renderer::new(intr) {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let scene = r.load_farm(&farm, &Style::default());
                let _ = ready_tx.send(Ok(()));
                while let Ok(job) = jobs.recv() {
                    let t0 = std::time::Instant::now();
                    let m = &job.view.moment;
                    let deer = crate::twin_camera::deer_of(m);
                    let light = crate::twin_camera::light_of(m);
                    let result = r
                        .render(&scene, &deer, &m.pose, &light)
                        .map_err(|e| format!("rendering a patrol frame: {e}"))
                        .and_then(|f| {
                            let img = RgbImage {
                                width: f.width,
                                height: f.height,
                                data: f.rgb,
                            };
                            detector
                                .detect(&img)
                                .map_err(|e| format!("detecting in a patrol frame: {e}"))
                        })
                        .map(|mut detections| {
                            let deer_boxes = detections.len();
                            detections.extend(job.view.clutter);
                            Rendered {
                                taken: job.taken,
                                detections,
                                deer_boxes,
                                took_ms: t0.elapsed().as_secs_f64() * 1e3,
                            }
                        });
                    if done.send(result).is_err() {
                        return;
                    }
                }
            })
            .context("cannot start the rendered patrol camera's thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(PatrolRenderer {
                tx,
                rx,
                busy: false,
                intr,
            }),
            Ok(Err(e)) => anyhow::bail!("the rendered patrol camera cannot render: {e}"),
            Err(_) => anyhow::bail!("the rendered patrol camera's thread ended at start"),
        }
    }

    /// A frame is being drawn.
    pub fn busy(&self) -> bool {
        self.busy
    }

    /// Whether `view` has a deer worth drawing.
    pub fn worth_drawing(&self, view: &VisitorView) -> bool {
        crate::twin_camera::any_deer_in_view(self.intr, &view.moment)
    }

    /// Asks for the frame taken at `taken` of `view`; false if one is
    /// being drawn.
    pub fn request(&mut self, taken: Timestamp, view: VisitorView) -> bool {
        if self.busy {
            return false;
        }
        self.busy = self.tx.try_send(Job { taken, view }).is_ok();
        self.busy
    }

    /// The frame asked for, once it is done.
    pub fn poll(&mut self) -> Option<Result<Rendered, String>> {
        if !self.busy {
            return None;
        }
        match self.rx.try_recv() {
            Ok(r) => {
                self.busy = false;
                Some(r)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.busy = false;
                Some(Err("the rendered patrol camera's thread ended".into()))
            }
        }
    }
}
