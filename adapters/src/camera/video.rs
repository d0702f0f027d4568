//! Video files as camera frames, read one frame at a time: Motion JPEG
//! (`.mjpeg`/`.mjpg`, JPEG images back to back, as `ffmpeg -f mjpeg` and
//! many cameras write) and YUV4MPEG2 (`.y4m`, uncompressed, as `ffmpeg
//! -f yuv4mpegpipe` writes). Other containers are converted with ffmpeg
//! first (the README has the commands). A damaged frame is an error for that
//! frame; never reads the whole file into memory.

use super::pixels::{self, Chroma, Range};
use crate::onnx::RgbImage;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The file extensions taken as video.
pub fn is_video_path(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "mjpeg" | "mjpg" | "y4m"))
}

#[derive(Debug)]
enum Kind {
    Mjpeg,
    Y4m {
        width: u32,
        height: u32,
        chroma: Chroma,
        range: Range,
        data_start: u64,
    },
}

/// An open video file.
#[derive(Debug)]
pub struct VideoFile {
    path: PathBuf,
    r: BufReader<File>,
    kind: Kind,
    /// Frames read so far since the start (or the last rewind).
    pub frames_read: u64,
}

/// Largest JPEG frame accepted, bytes.
const MAX_JPEG: usize = 64 << 20;

impl VideoFile {
    /// Opens `path` and reads its header (Y4M) or checks its first bytes (MJPEG).
    pub fn open(path: &Path) -> Result<VideoFile, String> {
        let name = path.display().to_string();
        let f = File::open(path).map_err(|e| format!("video {name}: {e}"))?;
        let mut r = BufReader::with_capacity(1 << 20, f);
        let head = r.fill_buf().map_err(|e| format!("video {name}: {e}"))?;
        let kind = if head.starts_with(b"YUV4MPEG2") {
            let mut line = Vec::new();
            r.read_until(b'\n', &mut line)
                .map_err(|e| format!("video {name}: {e}"))?;
            let (width, height, chroma, range) =
                y4m_header(&line).map_err(|e| format!("video {name}: Y4M header: {e}"))?;
            Kind::Y4m {
                width,
                height,
                chroma,
                range,
                data_start: line.len() as u64,
            }
        } else if head.starts_with(&[0xff, 0xd8]) {
            Kind::Mjpeg
        } else if head.is_empty() {
            return Err(format!("video {name}: the file is empty"));
        } else {
            return Err(format!(
                "video {name}: neither Motion JPEG nor YUV4MPEG2 (convert it with ffmpeg: -f mjpeg or -f yuv4mpegpipe)"
            ));
        };
        Ok(VideoFile {
            path: path.to_path_buf(),
            r,
            kind,
            frames_read: 0,
        })
    }

    /// The file's name, for the log.
    pub fn name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    }

    /// The next frame, `Ok(None)` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<RgbImage>, String> {
        let k = self.frames_read;
        let name = self.path.display().to_string();
        let out = match self.kind {
            Kind::Mjpeg => match next_jpeg(&mut self.r) {
                Ok(None) => None,
                Ok(Some(bytes)) => Some(RgbImage::decode(&bytes)),
                Err(e) => return Err(format!("video {name}, frame {k}: {e}")),
            },
            Kind::Y4m {
                width,
                height,
                chroma,
                range,
                ..
            } => match next_y4m(&mut self.r, width, height, chroma, range) {
                Ok(None) => None,
                Ok(Some(img)) => Some(Ok(img)),
                Err(e) => return Err(format!("video {name}, frame {k}: {e}")),
            },
        };
        match out {
            None => Ok(None),
            Some(img) => {
                self.frames_read += 1;
                img.map(Some)
                    .map_err(|e| format!("video {name}, frame {k}: {e}"))
            }
        }
    }

    /// Back to the first frame.
    pub fn rewind(&mut self) -> Result<(), String> {
        let start = match self.kind {
            Kind::Mjpeg => 0,
            Kind::Y4m { data_start, .. } => data_start,
        };
        self.r
            .seek(SeekFrom::Start(start))
            .map_err(|e| format!("video {}: {e}", self.path.display()))?;
        self.frames_read = 0;
        Ok(())
    }
}

/// Width, height, chroma and range from a Y4M stream header line.
fn y4m_header(line: &[u8]) -> Result<(u32, u32, Chroma, Range), String> {
    let text = std::str::from_utf8(line).map_err(|_| "not ASCII".to_string())?;
    let (mut w, mut h, mut chroma, mut range) = (None, None, Chroma::C420, Range::Limited);
    for tok in text.trim_end().split(' ').skip(1) {
        let (tag, val) = tok.split_at(tok.len().min(1));
        match tag {
            "W" => w = val.parse::<u32>().ok(),
            "H" => h = val.parse::<u32>().ok(),
            "C" => {
                chroma = match val {
                    "420jpeg" | "420paldv" | "420mpeg2" | "420" => Chroma::C420,
                    "422" => Chroma::C422,
                    "444" => Chroma::C444,
                    "mono" => Chroma::Mono,
                    other => {
                        return Err(format!(
                            "colour space C{other} is not supported (8-bit 420, 422, 444 or mono)"
                        ));
                    }
                }
            }
            "X" if val == "COLORRANGE=FULL" => range = Range::Full,
            _ => {}
        }
    }
    let (Some(w), Some(h)) = (w, h) else {
        return Err("no W or H".into());
    };
    if w == 0 || h == 0 || w > crate::onnx::image::MAX_SIDE || h > crate::onnx::image::MAX_SIDE {
        return Err(format!("size {w} x {h} is out of range"));
    }
    Ok((w, h, chroma, range))
}

fn next_y4m(
    r: &mut BufReader<File>,
    w: u32,
    h: u32,
    chroma: Chroma,
    range: Range,
) -> Result<Option<RgbImage>, String> {
    let mut line = Vec::new();
    let n = r
        .by_ref()
        .take(1024)
        .read_until(b'\n', &mut line)
        .map_err(|e| e.to_string())?;
    if n == 0 {
        return Ok(None);
    }
    if !line.starts_with(b"FRAME") || !line.ends_with(b"\n") {
        return Err("no FRAME header where one should start".into());
    }
    let mut data = vec![0u8; chroma.frame_len(w as usize, h as usize)];
    r.read_exact(&mut data)
        .map_err(|e| format!("the frame is cut short ({e})"))?;
    pixels::planar(&data, w, h, chroma, range).map(Some)
}

/// One byte, `None` at the end of the file.
fn byte(r: &mut impl BufRead) -> Result<Option<u8>, String> {
    let buf = r.fill_buf().map_err(|e| e.to_string())?;
    let Some(&b) = buf.first() else {
        return Ok(None);
    };
    r.consume(1);
    Ok(Some(b))
}

/// The next whole JPEG image (SOI to EOI) of a Motion JPEG stream, walking
/// its marker segments so that an EOI inside an embedded thumbnail or in
/// entropy-coded data is never taken for the end. Bytes between images are
/// skipped.
fn next_jpeg(r: &mut impl BufRead) -> Result<Option<Vec<u8>>, String> {
    // Find SOI.
    let mut prev = None;
    loop {
        match byte(r)? {
            None => return Ok(None),
            Some(0xd8) if prev == Some(0xff) => break,
            b => prev = b,
        }
    }
    let mut out = vec![0xff, 0xd8];
    // A marker code the entropy-coded data ended on, still to be walked.
    let mut pending = None;
    loop {
        let code = match pending.take() {
            Some(c) => c,
            None => {
                let b = need(r)?;
                if b != 0xff {
                    return Err(format!(
                        "expected a JPEG marker at byte {}, found 0x{b:02x}",
                        out.len()
                    ));
                }
                marker_code(r)?
            }
        };
        out.extend([0xff, code]);
        match code {
            0xd9 => return Ok(Some(out)),
            0x01 | 0xd0..=0xd7 => continue,
            _ => {}
        }
        // The segment: a big-endian length that counts itself, then data.
        let (hi, lo) = (need(r)?, need(r)?);
        let len = usize::from(hi) << 8 | usize::from(lo);
        if len < 2 {
            return Err(format!("a JPEG segment length of {len}"));
        }
        out.extend([hi, lo]);
        let start = out.len();
        out.resize(start + len - 2, 0);
        r.read_exact(&mut out[start..]).map_err(|_| cut())?;
        if code == 0xda {
            pending = Some(entropy_coded(r, &mut out)?);
        }
        if out.len() > MAX_JPEG {
            return Err(format!("a JPEG frame over {} MiB", MAX_JPEG >> 20));
        }
    }
}

fn cut() -> String {
    "the file ends inside a JPEG image".to_string()
}

/// One byte that must be there.
fn need(r: &mut impl BufRead) -> Result<u8, String> {
    byte(r)?.ok_or_else(cut)
}

/// After a 0xff: the marker's code, past any 0xff fill bytes.
fn marker_code(r: &mut impl BufRead) -> Result<u8, String> {
    let mut b = need(r)?;
    while b == 0xff {
        b = need(r)?;
    }
    Ok(b)
}

/// Copies a scan's entropy-coded data (stuffed 0xff00 and restart markers
/// included) into `out`; gives the code of the marker that ends it.
fn entropy_coded(r: &mut impl BufRead, out: &mut Vec<u8>) -> Result<u8, String> {
    loop {
        let c = need(r)?;
        if c != 0xff {
            out.push(c);
            continue;
        }
        let d = marker_code(r)?;
        if d == 0x00 || (0xd0..=0xd7).contains(&d) {
            out.extend([0xff, d]);
            continue;
        }
        return Ok(d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn y4m_headers() {
        let (w, h, c, r) =
            y4m_header(b"YUV4MPEG2 W640 H480 F30:1 Ip A1:1 C420jpeg XYSCSS=420JPEG\n")
                .expect("parses");
        assert_eq!((w, h, c, r), (640, 480, Chroma::C420, Range::Limited));
        let (_, _, c, r) = y4m_header(b"YUV4MPEG2 W8 H8 Cmono XCOLORRANGE=FULL\n").expect("parses");
        assert_eq!((c, r), (Chroma::Mono, Range::Full));
        let e = y4m_header(b"YUV4MPEG2 W8 H8 C420p10\n").expect_err("10-bit");
        assert!(e.contains("C420p10"), "{e}");
        assert!(
            y4m_header(b"YUV4MPEG2 W8\n")
                .expect_err("no height")
                .contains("no W or H")
        );
        assert!(y4m_header(b"YUV4MPEG2 W0 H8\n").is_err());
    }

    #[test]
    fn jpeg_walk_skips_false_ends() {
        // SOI, an APP1 segment holding FF D9, SOS with stuffed FF00 and a
        // restart marker, EOI; then garbage and a second image.
        let one: Vec<u8> = vec![
            0xff, 0xd8, 0xff, 0xe1, 0x00, 0x04, 0xff, 0xd9, 0xff, 0xda, 0x00, 0x02, 0x12, 0xff,
            0x00, 0x34, 0xff, 0xd0, 0x56, 0xff, 0xd9,
        ];
        let mut stream = one.clone();
        stream.extend([0x00, 0x11]);
        stream.extend(&one);
        let mut r = std::io::Cursor::new(stream);
        assert_eq!(next_jpeg(&mut r).expect("first"), Some(one.clone()));
        assert_eq!(next_jpeg(&mut r).expect("second"), Some(one.clone()));
        assert_eq!(next_jpeg(&mut r).expect("end"), None);
        let mut cut = std::io::Cursor::new(one[..15].to_vec());
        assert!(
            next_jpeg(&mut cut)
                .expect_err("cut")
                .contains("ends inside")
        );
    }
}
