//! Camera frames to detections (feature `onnx`): a frame source and the
//! thread that runs the ONNX detector on it, so the mission loop never
//! waits on inference.
//!
//! Sources: a folder of PNG/JPEG frames in name order (bench tests, replays
//! of recorded flights), optionally looping. Live V4L2 capture is not in
//! this build (there is no camera here to test it against). Each result
//! carries when the frame was taken and how long detection took, so the
//! caller can attach the camera pose from telemetry at that moment. The
//! thread only detects; what a detection means is the core's business.

use crate::onnx::image::is_image_path;
use crate::onnx::{Detector, RgbImage};
use guard_core::vision::Detection;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, sync_channel};
use std::time::{Duration, Instant};

/// Where frames come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// Image files in name order.
    Folder {
        /// The frames.
        files: Vec<PathBuf>,
        /// Start again after the last one.
        looping: bool,
    },
}

impl Source {
    /// The PNG and JPEG files directly in `dir`, sorted by name.
    pub fn folder(dir: &Path, looping: bool) -> Result<Source, String> {
        let rd =
            std::fs::read_dir(dir).map_err(|e| format!("camera folder {}: {e}", dir.display()))?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_image_path(p))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(format!(
                "camera folder {}: no PNG or JPEG frames",
                dir.display()
            ));
        }
        Ok(Source::Folder { files, looping })
    }
}

/// One frame's detections.
#[derive(Debug, Clone)]
pub struct Detected {
    /// Frame number from the start, 0-based.
    pub frame: u64,
    /// When the frame was taken (read, for a folder).
    pub taken: Instant,
    /// From taking the frame to having its detections.
    pub latency: Duration,
    /// What was found, in the frame's pixels.
    pub detections: Vec<Detection>,
    /// The frame's width and height, pixels.
    pub size_px: (u32, u32),
    /// Which file, for the log.
    pub name: String,
}

/// The detection thread; stops and joins when dropped.
pub struct CameraThread {
    rx: Receiver<Result<Detected, String>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl CameraThread {
    /// Starts taking frames from `source` at most `fps` a second and
    /// detecting deer in them. A frame that cannot be read is reported and
    /// skipped; the end of a non-looping folder ends the thread.
    pub fn spawn(source: Source, mut detector: Detector, fps: f64) -> CameraThread {
        let (tx, rx) = sync_channel(4);
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let period = Duration::from_secs_f64(1.0 / fps.clamp(0.1, 120.0));
        let handle = std::thread::spawn(move || {
            let Source::Folder { files, looping } = source;
            let mut k: u64 = 0;
            let mut next = Instant::now();
            loop {
                if flag.load(Ordering::Relaxed) {
                    return;
                }
                let i = (k as usize) % files.len();
                if !looping && k as usize >= files.len() {
                    return;
                }
                let now = Instant::now();
                if now < next {
                    std::thread::sleep(next - now);
                }
                next += period;
                let taken = Instant::now();
                let f = &files[i];
                let msg = RgbImage::read(f)
                    .map_err(|e| e.to_string())
                    .and_then(|img| {
                        let d = detector.detect(&img).map_err(|e| e.to_string())?;
                        Ok((d, (img.width, img.height)))
                    })
                    .map(|(detections, size_px)| Detected {
                        frame: k,
                        taken,
                        latency: taken.elapsed(),
                        detections,
                        size_px,
                        name: f
                            .file_name()
                            .map(|n| n.to_string_lossy().to_string())
                            .unwrap_or_default(),
                    });
                k += 1;
                // A full queue drops the frame: the mission wants fresh ones.
                match tx.try_send(msg) {
                    Ok(()) | Err(std::sync::mpsc::TrySendError::Full(_)) => {}
                    Err(std::sync::mpsc::TrySendError::Disconnected(_)) => return,
                }
            }
        });
        CameraThread {
            rx,
            stop,
            handle: Some(handle),
        }
    }

    /// The next result, without waiting.
    pub fn poll(&self) -> Polled {
        match self.rx.try_recv() {
            Ok(r) => Polled::Frame(r),
            Err(TryRecvError::Empty) => Polled::Empty,
            Err(TryRecvError::Disconnected) => Polled::Ended,
        }
    }
}

/// What [`CameraThread::poll`] found.
#[derive(Debug)]
pub enum Polled {
    /// A frame's detections, or why the frame failed.
    Frame(Result<Detected, String>),
    /// Nothing yet.
    Empty,
    /// The source is exhausted (a non-looping folder) and all was taken.
    Ended,
}

impl Drop for CameraThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
