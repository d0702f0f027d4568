//! What the benchmarks share: the paper's farm from its fixture, and a
//! rendered patrol frame of it with a herd.

use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;

/// The paper's farm, read from `fixtures/farms/guard-paper.geojson`.
pub fn paper_farm() -> Farm {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/farms/guard-paper.geojson"
    ))
    .expect("paper farm fixture");
    parse_farm(&text).expect("valid fixture")
}

/// A 640 x 640 frame of the paper's farm with a herd of four, rendered
/// from 15 m by day; `None` (saying why) where nothing can render.
#[allow(dead_code)]
pub fn herd_frame() -> Option<guard_adapters::onnx::RgbImage> {
    use guard_core::camera::{CameraPose, Intrinsics};
    use guard_render::{Deer, DeerPose, Light, LightKind, Renderer, Style};
    let r = match Renderer::new(Intrinsics::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("detector bench skipped: {e}");
            return None;
        }
    };
    let m = r.load_farm(&paper_farm(), &Style::default());
    let deer: Vec<Deer> = (0..4)
        .map(|k| Deer {
            position_m: [98.0 + 3.0 * k as f64, 112.0 + k as f64],
            heading_rad: k as f64,
            pose: DeerPose::ALL[k % 5],
            scale: 1.0,
            coat: 0.3,
            shade: 1.0,
            stride: 0.2,
        })
        .collect();
    let pose = CameraPose {
        position_m: [100.0, 95.0, 15.0],
        yaw_rad: std::f64::consts::FRAC_PI_2,
        pitch_rad: (-60.0f64).to_radians(),
    };
    let f = r
        .render(&m, &deer, &pose, &Light::nominal(LightKind::Day))
        .ok()?;
    Some(guard_adapters::onnx::RgbImage {
        width: f.width,
        height: f.height,
        data: f.rgb,
    })
}
