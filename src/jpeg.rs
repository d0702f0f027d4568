//! RGB frames as JPEG (quality 85), the one way the command-line program
//! compresses camera frames: for the station's page, flight records and
//! the closed-loop video.

/// 8-bit RGB pixels, `width` x `height`, as JPEG bytes.
pub fn encode(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let (w, h) = u16::try_from(width)
        .ok()
        .zip(u16::try_from(height).ok())
        .ok_or_else(|| format!("a {width} x {height} frame is too large for JPEG"))?;
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, 85)
        .encode(rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| e.to_string())?;
    Ok(out)
}
