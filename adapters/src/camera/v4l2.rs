//! Live capture from a V4L2 camera (feature `v4l2`, the `v4l` crate):
//! opens the device, checks it can capture and stream, picks a pixel format
//! this module converts (YUYV, Motion JPEG, RGB24/BGR24 or 8-bit grey) at the
//! size asked for, and streams through four memory-mapped buffers. Each
//! frame carries the moment the driver stamped it, so the caller can take
//! the camera pose from telemetry at that time. Never decides anything and
//! never blocks for more than its poll timeout.

use super::pixels::{self, Range};
use crate::onnx::RgbImage;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use v4l::buffer::Type;
use v4l::capability::Flags;
use v4l::format::FourCC;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;

/// The formats converted here, in order of preference.
pub const FORMATS: [&[u8; 4]; 6] = [b"YUYV", b"MJPG", b"RGB3", b"BGR3", b"GREY", b"JPEG"];

/// What to open.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceSpec {
    /// The device node, e.g. /dev/video0.
    pub path: PathBuf,
    /// Width and height to ask for; the device's current size when `None`.
    pub size: Option<(u32, u32)>,
}

/// An open, streaming capture device.
pub struct Capturer {
    stream: Stream<'static>,
    /// How its frames are laid out.
    pub layout: Layout,
    /// A description for the log: driver, card, format and size.
    pub description: String,
}

impl std::fmt::Debug for Capturer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Capturer({})", self.description)
    }
}

/// The negotiated format of a device's frames.
#[derive(Debug, Clone)]
pub struct Layout {
    name: String,
    width: u32,
    height: u32,
    stride: usize,
    fourcc: [u8; 4],
}

/// One captured frame, still in the camera's format.
pub struct Raw<'a> {
    /// The bytes the driver filled.
    pub data: &'a [u8],
    /// How they are laid out.
    pub layout: &'a Layout,
    /// When the driver stamped it.
    pub taken: Instant,
    /// The driver's frame counter.
    pub sequence: u32,
}

impl Raw<'_> {
    /// The frame in RGB.
    pub fn to_rgb(&self) -> Result<RgbImage, String> {
        self.layout.convert(self.data)
    }
}

fn fourcc_text(f: &[u8; 4]) -> String {
    String::from_utf8_lossy(f).into_owned()
}

impl Capturer {
    /// Opens and configures the device; errors name the device and the fault.
    pub fn open(spec: &DeviceSpec) -> Result<Capturer, String> {
        let name = spec.path.display().to_string();
        let dev = v4l::Device::with_path(&spec.path).map_err(|e| format!("camera {name}: {e}"))?;
        let caps = dev
            .query_caps()
            .map_err(|e| format!("camera {name}: not a V4L2 device (VIDIOC_QUERYCAP: {e})"))?;
        if !caps.capabilities.contains(Flags::VIDEO_CAPTURE) {
            return Err(format!(
                "camera {name}: {} ({}) cannot capture video (capabilities {:?})",
                caps.card, caps.driver, caps.capabilities
            ));
        }
        if !caps.capabilities.contains(Flags::STREAMING) {
            return Err(format!(
                "camera {name}: {} ({}) does not stream (no memory-mapped I/O)",
                caps.card, caps.driver
            ));
        }
        let current = dev
            .format()
            .map_err(|e| format!("camera {name}: VIDIOC_G_FMT: {e}"))?;
        let (w, h) = spec.size.unwrap_or((current.width, current.height));
        let offered: Vec<[u8; 4]> = dev
            .enum_formats()
            .map_err(|e| format!("camera {name}: VIDIOC_ENUM_FMT: {e}"))?
            .iter()
            .map(|d| d.fourcc.repr)
            .collect();
        let mut chosen = None;
        for want in FORMATS.iter().filter(|f| offered.contains(f)) {
            let mut fmt = current;
            fmt.width = w;
            fmt.height = h;
            fmt.fourcc = FourCC::new(want);
            match dev.set_format(&fmt) {
                Ok(got) if FORMATS.contains(&&got.fourcc.repr) => {
                    chosen = Some(got);
                    break;
                }
                Ok(_) | Err(_) => continue,
            }
        }
        let Some(fmt) = chosen else {
            let list: Vec<String> = offered.iter().map(fourcc_text).collect();
            return Err(format!(
                "camera {name}: none of its formats [{}] is one guard converts [{}]",
                list.join(", "),
                FORMATS
                    .iter()
                    .map(|f| fourcc_text(f))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        };
        if spec.size.is_some_and(|s| s != (fmt.width, fmt.height)) {
            eprintln!(
                "camera {name}: asked for {w} x {h}, the device gives {} x {}",
                fmt.width, fmt.height
            );
        }
        let mut stream = Stream::with_buffers(&dev, Type::VideoCapture, 4)
            .map_err(|e| format!("camera {name}: memory-mapped buffers: {e}"))?;
        stream.set_timeout(Duration::from_millis(500));
        let description = format!(
            "{} ({}, {}) {} {} x {}",
            caps.card,
            caps.driver,
            caps.bus,
            fourcc_text(&fmt.fourcc.repr),
            fmt.width,
            fmt.height
        );
        Ok(Capturer {
            stream,
            layout: Layout {
                name,
                width: fmt.width,
                height: fmt.height,
                stride: fmt.stride as usize,
                fourcc: fmt.fourcc.repr,
            },
            description,
        })
    }

    /// The next frame; `Ok(None)` when none came within the poll timeout.
    pub fn capture(&mut self) -> Result<Option<Raw<'_>>, String> {
        let (data, meta) = match self.stream.next() {
            Ok(x) => x,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(None),
            Err(e) => return Err(format!("camera {}: VIDIOC_DQBUF: {e}", self.layout.name)),
        };
        let used = (meta.bytesused as usize).min(data.len());
        let stamp = Duration::from_secs(meta.timestamp.sec.max(0) as u64)
            + Duration::from_micros(meta.timestamp.usec.max(0) as u64);
        Ok(Some(Raw {
            data: &data[..used],
            layout: &self.layout,
            taken: taken_at(stamp),
            sequence: meta.sequence,
        }))
    }
}

impl Layout {
    /// A captured frame to RGB.
    pub fn convert(&self, data: &[u8]) -> Result<RgbImage, String> {
        let (w, h, s) = (self.width, self.height, self.stride);
        match &self.fourcc {
            b"YUYV" => pixels::yuyv(data, w, h, s, Range::Limited),
            b"RGB3" => pixels::rgb24(data, w, h, s, false),
            b"BGR3" => pixels::rgb24(data, w, h, s, true),
            b"GREY" => pixels::grey(data, w, h, s, Range::Full),
            _ => RgbImage::decode(data),
        }
        .map_err(|e| format!("camera {}: {e}", self.name))
    }
}

/// The `Instant` of a driver timestamp on CLOCK_MONOTONIC (what V4L2 uses,
/// and what `Instant` reads on Linux); now when the stamp is not plausible.
fn taken_at(stamp: Duration) -> Instant {
    let now = Instant::now();
    let mono = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    let mono = Duration::new(
        mono.tv_sec.max(0) as u64,
        mono.tv_nsec.clamp(0, 999_999_999) as u32,
    );
    match mono.checked_sub(stamp) {
        Some(age) if age < Duration::from_secs(2) => now.checked_sub(age).unwrap_or(now),
        _ => now,
    }
}

/// Parses a `WIDTHxHEIGHT` size.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("camera size {s:?}: expected WIDTHxHEIGHT, e.g. 1280x720");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(format!(
            "camera size {s:?}: each side must be 16..=8192 pixels"
        ));
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_that_are_not_cameras_are_refused_by_name() {
        let spec = |p: &str| DeviceSpec {
            path: PathBuf::from(p),
            size: None,
        };
        let e = Capturer::open(&spec("/dev/null")).expect_err("not a camera");
        assert!(
            e.contains("/dev/null") && e.contains("not a V4L2 device"),
            "{e}"
        );
        let e = Capturer::open(&spec("/nonexistent/video9")).expect_err("missing");
        assert!(e.contains("/nonexistent/video9"), "{e}");
    }

    #[test]
    fn each_negotiated_format_converts() {
        let layout = |fourcc: &[u8; 4], stride: usize| Layout {
            name: "/dev/video9".into(),
            width: 2,
            height: 1,
            stride,
            fourcc: *fourcc,
        };
        let white = vec![255u8; 6];
        assert_eq!(
            layout(b"YUYV", 4)
                .convert(&[235, 128, 235, 128])
                .expect("YUYV")
                .data,
            white
        );
        assert_eq!(
            layout(b"RGB3", 6)
                .convert(&[1, 2, 3, 4, 5, 6])
                .expect("RGB3")
                .data,
            [1, 2, 3, 4, 5, 6]
        );
        assert_eq!(
            layout(b"BGR3", 6)
                .convert(&[1, 2, 3, 4, 5, 6])
                .expect("BGR3")
                .data,
            [3, 2, 1, 6, 5, 4]
        );
        assert_eq!(
            layout(b"GREY", 2).convert(&[255, 255]).expect("GREY").data,
            white
        );
        let e = layout(b"MJPG", 0)
            .convert(&[0xff, 0xd8, 0, 0])
            .expect_err("a broken JPEG");
        assert!(e.starts_with("camera /dev/video9: "), "{e}");
        let e = layout(b"YUYV", 4).convert(&[235, 128]).expect_err("short");
        assert!(
            e.contains("/dev/video9") && e.contains("needs 4 bytes"),
            "{e}"
        );
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("1280x720"), Ok((1280, 720)));
        assert!(parse_size("1280").is_err());
        assert!(parse_size("0x720").is_err());
    }

    #[test]
    fn stamps_map_to_instants() {
        let mono = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        let stamp =
            Duration::new(mono.tv_sec as u64, mono.tv_nsec as u32) - Duration::from_millis(100);
        let t = taken_at(stamp);
        let age = t.elapsed();
        assert!(
            age >= Duration::from_millis(99) && age < Duration::from_millis(600),
            "{age:?}"
        );
        // A stamp from another clock (far in the past) is taken as now.
        assert!(taken_at(Duration::from_secs(1)).elapsed() < Duration::from_millis(100));
    }
}
