//! Camera frames to detections (feature `onnx`): a frame source and the
//! thread that runs the ONNX detector on it, so the mission loop never
//! waits on inference.
//!
//! Sources: a folder of PNG/JPEG frames in name order or a video file
//! ([`video`]: Motion JPEG or Y4M), both for bench tests and replays of
//! recorded flights and optionally looping, and a live V4L2 camera
//! ([`v4l2`], feature `v4l2`). Each result carries when the frame was taken
//! (the driver's stamp for a live camera) and how long detection took, so
//! the caller can attach the camera pose from telemetry at that moment. The
//! thread only detects; what a detection means is the core's business.

pub mod pixels;
#[cfg(feature = "v4l2")]
pub mod v4l2;
pub mod video;

use crate::onnx::image::is_image_path;
use crate::onnx::{Detector, RgbImage};
use guard_core::vision::Detection;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, sync_channel};
use std::time::{Duration, Instant};
pub use video::{VideoFile, is_video_path};

/// Where frames come from.
#[derive(Debug)]
pub enum Source {
    /// Image files in name order.
    Folder {
        /// The frames.
        files: Vec<PathBuf>,
        /// Start again after the last one.
        looping: bool,
    },
    /// A Motion JPEG or Y4M file, opened, frame after frame.
    Video {
        /// The file, its header read.
        file: VideoFile,
        /// Start again after the last frame.
        looping: bool,
    },
    /// A live V4L2 camera, opened and configured.
    #[cfg(feature = "v4l2")]
    Device(v4l2::Capturer),
}

impl Source {
    /// A folder of frames or a video file, told apart by what `path` is.
    pub fn recorded(path: &Path, looping: bool) -> Result<Source, String> {
        if path.is_dir() {
            return Self::folder(path, looping);
        }
        if !path.exists() {
            return Err(format!("{}: no such folder or video file", path.display()));
        }
        if !is_video_path(path) {
            return Err(format!(
                "{}: neither a folder of frames nor a video file (.mjpeg, .mjpg, .y4m)",
                path.display()
            ));
        }
        // Opened now, so that a bad file is refused before flight.
        Ok(Source::Video {
            file: VideoFile::open(path)?,
            looping,
        })
    }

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

/// Frames in a row that may fail before the camera thread gives up.
const MAX_FAILURES: u32 = 20;

/// One frame ready for the detector.
struct Frame {
    image: RgbImage,
    taken: Instant,
    name: String,
}

/// A source opened in the capture thread.
enum Reader {
    Folder {
        files: Vec<PathBuf>,
        looping: bool,
        next: usize,
    },
    Video {
        file: VideoFile,
        looping: bool,
        name: String,
    },
    #[cfg(feature = "v4l2")]
    Device(v4l2::Capturer),
}

impl Reader {
    fn open(source: Source) -> Result<Reader, String> {
        Ok(match source {
            Source::Folder { files, looping } => Reader::Folder {
                files,
                looping,
                next: 0,
            },
            Source::Video { file, looping } => Reader::Video {
                name: file.name(),
                file,
                looping,
            },
            #[cfg(feature = "v4l2")]
            Source::Device(cap) => Reader::Device(cap),
        })
    }

    /// Waits for the moment `due` (a recorded source) or for the first
    /// camera frame stamped at or after it (a live one, whose earlier frames
    /// are dropped), then gives that frame; `None` when the source has
    /// ended, `Some(Err)` for a frame that could not be read.
    #[cfg_attr(not(feature = "v4l2"), allow(unused_variables))]
    fn next(&mut self, due: Instant, stop: &AtomicBool) -> Option<Result<Frame, String>> {
        match self {
            Reader::Folder {
                files,
                looping,
                next,
            } => {
                if *next >= files.len() {
                    if !*looping {
                        return None;
                    }
                    *next = 0;
                }
                sleep_until(due);
                let f = &files[*next];
                *next += 1;
                let taken = Instant::now();
                Some(RgbImage::read(f).map_err(|e| e.to_string()).map(|image| {
                    Frame {
                        image,
                        taken,
                        name: f
                            .file_name()
                            .map(|n| n.to_string_lossy().to_string())
                            .unwrap_or_default(),
                    }
                }))
            }
            Reader::Video {
                file,
                looping,
                name,
            } => {
                sleep_until(due);
                let taken = Instant::now();
                let k = file.frames_read;
                let got = match file.next_frame() {
                    Ok(None) if *looping && k > 0 => match file.rewind() {
                        Ok(()) => file.next_frame(),
                        Err(e) => Err(e),
                    },
                    other => other,
                };
                let k = file.frames_read.saturating_sub(1);
                match got {
                    Ok(None) => None,
                    Ok(Some(image)) => Some(Ok(Frame {
                        image,
                        taken,
                        name: format!("{name}#{k}"),
                    })),
                    Err(e) => {
                        // A damaged file is not read again frame by frame.
                        *looping = false;
                        Some(Err(e))
                    }
                }
            }
            #[cfg(feature = "v4l2")]
            Reader::Device(cap) => loop {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                match cap.capture() {
                    Ok(None) => continue,
                    Ok(Some(raw)) if raw.taken < due => continue,
                    Ok(Some(raw)) => {
                        let (taken, name) = (raw.taken, format!("frame {}", raw.sequence));
                        return Some(raw.to_rgb().map(|image| Frame { image, taken, name }));
                    }
                    Err(e) => return Some(Err(e)),
                }
            },
        }
    }
}

fn sleep_until(t: Instant) {
    let now = Instant::now();
    if now < t {
        std::thread::sleep(t - now);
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
    /// The dock's ArUco tags in the frame, when the thread was asked to
    /// look for them (`guard fly --dry-run`); empty otherwise.
    pub tags: Vec<guard_core::vision::aruco::Detected>,
    /// The frame's pixels, for one frame with deer a second at most, when
    /// the thread was asked to keep them ([`CameraThread::keep_images`]):
    /// for a ground station or a flight record.
    pub image: Option<RgbImage>,
}

/// The ArUco tags of `dict` in an RGB frame (grey as OpenCV computes it).
pub fn find_tags(
    img: &RgbImage,
    dict: guard_core::vision::aruco::Dictionary,
) -> Vec<guard_core::vision::aruco::Detected> {
    use guard_core::vision::aruco::{GreyImage, Params, detect, grey_from_rgb};
    let grey = grey_from_rgb(&img.data);
    GreyImage::new(img.width as usize, img.height as usize, &grey)
        .map_or_else(Vec::new, |g| detect(&g, dict, &Params::default()))
}

/// The detection thread; stops and joins when dropped.
pub struct CameraThread {
    rx: Receiver<Result<Detected, String>>,
    stop: Arc<AtomicBool>,
    keep: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl CameraThread {
    /// Starts taking frames from `source` at most `fps` a second and
    /// detecting deer in them. A frame that cannot be read is reported and
    /// skipped, and 20 failures in a row end the thread; a source that
    /// cannot be opened is reported and ends it, as does the end of a
    /// non-looping recording.
    ///
    /// With `tags`, each frame is also searched for ArUco tags of that
    /// dictionary (the dock's), in [`Detected::tags`].
    pub fn spawn(
        source: Source,
        mut detector: Detector,
        fps: f64,
        tags: Option<guard_core::vision::aruco::Dictionary>,
    ) -> CameraThread {
        let (tx, rx) = sync_channel(4);
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let keep = Arc::new(AtomicBool::new(false));
        let keeping = keep.clone();
        let mut kept_at: Option<Instant> = None;
        let period = Duration::from_secs_f64(1.0 / fps.clamp(0.1, 120.0));
        let handle = std::thread::spawn(move || {
            let mut reader = match Reader::open(source) {
                Ok(r) => r,
                Err(e) => {
                    let _ = tx.send(Err(e));
                    return;
                }
            };
            let mut k: u64 = 0;
            let mut failures = 0u32;
            let mut due = Instant::now();
            loop {
                if flag.load(Ordering::Relaxed) {
                    return;
                }
                let Some(frame) = reader.next(due, &flag) else {
                    return;
                };
                let now = Instant::now();
                due = due.max(now.checked_sub(period).unwrap_or(now)) + period;
                let msg = frame.and_then(|f| {
                    let detections = detector.detect(&f.image).map_err(|e| e.to_string())?;
                    let tags = tags.map_or_else(Vec::new, |dict| find_tags(&f.image, dict));
                    let keep_this = keeping.load(Ordering::Relaxed)
                        && !detections.is_empty()
                        && kept_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
                    let size_px = (f.image.width, f.image.height);
                    let image = keep_this.then(|| {
                        kept_at = Some(Instant::now());
                        f.image
                    });
                    Ok(Detected {
                        frame: k,
                        taken: f.taken,
                        latency: f.taken.elapsed(),
                        detections,
                        size_px,
                        name: f.name,
                        tags,
                        image,
                    })
                });
                k += 1;
                if msg.is_ok() {
                    failures = 0;
                } else {
                    failures += 1;
                    if failures >= MAX_FAILURES {
                        let _ = tx.try_send(msg);
                        let _ = tx.try_send(Err(format!(
                            "{MAX_FAILURES} frames in a row failed: the camera thread stops"
                        )));
                        return;
                    }
                    // A failing device answers at once: do not spin.
                    sleep_until(due);
                }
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
            keep,
            handle: Some(handle),
        }
    }

    /// Keeps the pixels of one frame with deer a second at most in
    /// [`Detected::image`] (off by default: frames are large).
    pub fn keep_images(&self, on: bool) {
        self.keep.store(on, Ordering::Relaxed);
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
    /// The source has ended (a non-looping recording, or one that could
    /// not be opened) and all was taken.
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tempdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("guard-camera-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    fn names(r: &mut Reader, n: usize) -> Vec<String> {
        let stop = AtomicBool::new(false);
        (0..n)
            .map_while(|_| r.next(Instant::now(), &stop))
            .map(|f| f.map(|f| f.name).unwrap_or_else(|e| format!("error: {e}")))
            .collect()
    }

    #[test]
    fn folders_play_in_name_order_and_loop_when_asked() {
        let dir = tempdir("folder");
        for name in ["b.png", "a.png"] {
            let f = std::fs::File::create(dir.join(name)).expect("create");
            let mut enc = png::Encoder::new(f, 2, 1);
            enc.set_color(png::ColorType::Rgb);
            let mut w = enc.write_header().expect("header");
            w.write_image_data(&[0, 0, 0, 255, 255, 255]).expect("data");
        }
        std::fs::write(dir.join("notes.txt"), "not a frame").expect("write");
        let once = Source::recorded(&dir, false).expect("a folder");
        let mut r = Reader::open(once).expect("opens");
        assert_eq!(names(&mut r, 5), ["a.png", "b.png"]);
        let mut r = Reader::open(Source::folder(&dir, true).expect("a folder")).expect("opens");
        assert_eq!(names(&mut r, 3), ["a.png", "b.png", "a.png"]);
        let empty = tempdir("empty");
        assert!(
            Source::folder(&empty, false)
                .expect_err("no frames")
                .contains("no PNG or JPEG")
        );
    }

    #[test]
    fn video_files_number_their_frames_and_loop() {
        let dir = tempdir("video");
        let clip = dir.join("clip.y4m");
        let mut bytes = b"YUV4MPEG2 W2 H2 F4:1 C420jpeg\n".to_vec();
        for y in [16u8, 235] {
            bytes.extend(b"FRAME\n");
            bytes.extend([y, y, y, y, 128, 128]);
        }
        std::fs::write(&clip, &bytes).expect("write");
        let mut r = Reader::open(Source::recorded(&clip, true).expect("video")).expect("opens");
        assert_eq!(names(&mut r, 3), ["clip.y4m#0", "clip.y4m#1", "clip.y4m#0"]);
        let mut r = Reader::open(Source::recorded(&clip, false).expect("video")).expect("opens");
        assert_eq!(names(&mut r, 3), ["clip.y4m#0", "clip.y4m#1"]);
        // A frame cut short is reported once, and a looping clip then ends.
        std::fs::write(&clip, &bytes[..bytes.len() - 2]).expect("write");
        let mut r = Reader::open(Source::recorded(&clip, true).expect("video")).expect("opens");
        let got = names(&mut r, 4);
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(
            got[1].starts_with("error: video") && got[1].contains("frame 1"),
            "{got:?}"
        );
    }
}
