//! A simulated downward camera for flights against PX4 SITL: frames of the
//! farm rendered with `guard-render` from the simulator's true pose (never
//! PX4's estimate, so that the camera sees the estimate's error), searched
//! for the dock's ArUco tag. What it finds becomes a landing fix: where the
//! tag is from the vehicle, in farm metres, through PX4's heading estimate
//! as a real camera's would be.
//!
//! The camera looks straight down (a gimbal holds it level) from a mount
//! `mount_m` above the skids; SIH's ground is the pad's top. Rendering runs
//! on its own thread, one frame at a time; this module never flies
//! anything and never reads the truth for anything but drawing.

use anyhow::{Context, Result};
use glam::DVec3;
use guard_adapters::camera::find_tags;
use guard_adapters::flight::{TagCamera, TagSeen};
use guard_adapters::onnx::RgbImage;
use guard_core::camera::{Camera, CameraPose, Intrinsics};
use guard_core::farm::Farm;
use guard_core::landing::TagFix;
use guard_core::time::Timestamp;
use guard_core::vision::aruco::pose::{CameraMatrix, estimate_pose};
use guard_render::scene::DOCK_TAG_HEIGHT_M;
use guard_render::{Light, LightKind, Marker, Renderer, Style};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};

/// The camera's auto-exposure at night: the renderer's infrared
/// illuminator falls off with the square of the distance and is set for the
/// patrol's 15 m, so a camera a metre above the pad would see white; a real
/// one stops down. Day and dusk light are left as they are.
fn exposed(mut light: Light, height_m: f64) -> Light {
    if light.kind == LightKind::Night {
        light.exposure = (height_m / 15.0).powi(2).clamp(1e-3, 1.0);
    }
    light
}

/// The camera's thread.
pub struct SimCamera {
    tx: SyncSender<(Timestamp, CameraPose)>,
    rx: Receiver<Result<TagSeen, String>>,
    busy: bool,
    intr: Intrinsics,
    mount_m: f64,
    /// When the last frame asked for was taken (the flight's clock).
    last: Option<Timestamp>,
}

/// Frames a second at most, of the flight's clock (the simulator's, sped
/// up or not): a real landing camera's rate. A cap of the wall clock would
/// starve the landing of fixes at a speed factor (at 4x, 10 frames a wall
/// second are 2.5 a simulated one); at 1x this keeps software rendering to
/// a part of the cores that PX4 SITL and its links share.
const MAX_FPS: f64 = 10.0;

impl SimCamera {
    /// Starts the renderer (an error says why it cannot) for frames of
    /// `intr` of `farm` with its dock's `marker`, in `light`.
    pub fn spawn(
        farm: &Farm,
        intr: Intrinsics,
        marker: Marker,
        light: LightKind,
        mount_m: f64,
    ) -> Result<SimCamera> {
        let (tx, req_rx) = sync_channel::<(Timestamp, CameraPose)>(1);
        let (res_tx, rx) = sync_channel(2);
        let farm = farm.clone();
        let (ready_tx, ready_rx) = sync_channel(1);
        std::thread::Builder::new()
            .name("sim-camera".into())
            .spawn(move || {
                let r = match Renderer::new(intr) {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let style = Style {
                    marker,
                    ..Style::default()
                };
                let model = r.load_farm(&farm, &style);
                let nominal = Light::nominal(light);
                let k = CameraMatrix::from_fov(intr.width_px, intr.height_px, intr.hfov_deg);
                let _ = ready_tx.send(Ok(()));
                while let Ok((taken, pose)) = req_rx.recv() {
                    let t0 = std::time::Instant::now();
                    let light = exposed(nominal, pose.position_m[2]);
                    let seen = r.render(&model, &[], &pose, &light).map(|f| {
                        let img = RgbImage {
                            width: f.width,
                            height: f.height,
                            data: f.rgb,
                        };
                        let tag = find_tags(&img, marker.dictionary)
                            .iter()
                            .find(|d| d.id == marker.id)
                            .and_then(|d| estimate_pose(&d.corners, marker.side_m, &k))
                            .map(|p| p.translation);
                        TagSeen {
                            taken,
                            tag_in_camera_m: tag,
                            took_ms: t0.elapsed().as_secs_f64() * 1e3,
                        }
                    });
                    if res_tx.send(seen.map_err(|e| e.to_string())).is_err() {
                        return;
                    }
                }
            })
            .context("cannot start the simulated camera's thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(SimCamera {
                tx,
                rx,
                busy: false,
                intr,
                mount_m,
                last: None,
            }),
            Ok(Err(e)) => anyhow::bail!("the simulated camera cannot render: {e}"),
            Err(_) => anyhow::bail!("the simulated camera's thread ended at start"),
        }
    }
}

impl TagCamera for SimCamera {
    /// Asks for a frame from the vehicle's true position (farm metres, z
    /// above the pad's top) and heading, unless one is being drawn or the
    /// last was asked for less than a tenth of a second before (by the flight's clock); says whether
    /// it was taken.
    fn request(&mut self, taken: Timestamp, position_m: DVec3, yaw_rad: f64) -> bool {
        let soon = self.last.is_some_and(|t| {
            let gap = taken.since(t).as_secs_f64();
            // A clock that went back (a new flight's) is not "soon".
            (0.0..1.0 / MAX_FPS).contains(&gap)
        });
        if self.busy || soon {
            return false;
        }
        self.last = Some(taken);
        let pose = CameraPose {
            position_m: [
                position_m.x,
                position_m.y,
                position_m.z + DOCK_TAG_HEIGHT_M + self.mount_m,
            ],
            yaw_rad,
            pitch_rad: -std::f64::consts::FRAC_PI_2,
        };
        self.busy = self.tx.try_send((taken, pose)).is_ok();
        self.busy
    }

    /// The next frame's result, if one is done.
    fn poll(&mut self) -> Option<Result<TagSeen, String>> {
        match self.rx.try_recv() {
            Ok(r) => {
                self.busy = false;
                Some(r)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.busy = false;
                Some(Err("the simulated camera's thread ended".into()))
            }
        }
    }

    /// The tag's offset from the vehicle in farm metres, from where the
    /// camera saw it and PX4's heading estimate (what a real camera has).
    fn fix(&self, tag_in_camera_m: [f64; 3], yaw_estimate_rad: f64) -> TagFix {
        let cam = Camera::new(
            self.intr,
            &CameraPose {
                position_m: [0.0, 0.0, 0.0],
                yaw_rad: yaw_estimate_rad,
                pitch_rad: -std::f64::consts::FRAC_PI_2,
            },
        );
        let (right, down, _) = cam.axes();
        let [x, y, z] = tag_in_camera_m;
        let o = right * x + down * y;
        TagFix {
            offset_m: [o.x, o.y],
            height_m: z - self.mount_m,
            age_s: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper farm and its dock's pad.
    fn paper_farm() -> (Farm, DVec3) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/farms/guard-paper.geojson"
        );
        let farm = crate::files::read_farm(std::path::Path::new(path)).expect("farm");
        let pad = farm.stations[0].position;
        (farm, DVec3::new(pad.x, pad.y, 0.0))
    }

    /// The camera in `light`, or `None` (saying why) where nothing can
    /// render, unless GUARD_REQUIRE_RENDER is set.
    fn camera(farm: &Farm, light: LightKind) -> Option<SimCamera> {
        match SimCamera::spawn(farm, SIM, Marker::default(), light, 0.1) {
            Ok(c) => Some(c),
            Err(e) => {
                assert!(
                    std::env::var("GUARD_REQUIRE_RENDER").is_err(),
                    "GUARD_REQUIRE_RENDER is set but the camera fails: {e}"
                );
                eprintln!("skipped: {e}");
                None
            }
        }
    }

    /// One frame from `p` (farm metres, z above the pad) turned `yaw`,
    /// each a simulated second after the last.
    fn frame(cam: &mut SimCamera, p: DVec3, yaw: f64) -> TagSeen {
        let t0 = std::time::Instant::now();
        let taken = cam
            .last
            .map_or(Timestamp(0), |t| Timestamp(t.0 + 1_000_000));
        while !cam.request(taken, p, yaw) {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        loop {
            if let Some(r) = cam.poll() {
                return r.expect("a frame");
            }
            assert!(t0.elapsed().as_secs() < 30, "no frame in 30 s");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    /// Renders the paper farm's dock from above, off-centre and turned, and
    /// checks the fix against where the tag truly is.
    #[test]
    fn the_fix_points_at_the_tag_from_every_height_and_light() {
        let (farm, pad) = paper_farm();
        for light in [LightKind::Night, LightKind::Dusk] {
            let Some(mut cam) = camera(&farm, light) else {
                return;
            };
            for (h, off, yaw_deg) in [
                (3.0, [0.4, -0.3], 30.0),
                (1.2, [0.15, 0.1], 200.0),
                (0.3, [0.02, -0.03], 95.0),
            ] {
                let yaw = f64::to_radians(yaw_deg);
                let seen = frame(&mut cam, DVec3::new(pad.x - off[0], pad.y - off[1], h), yaw);
                let tag = seen
                    .tag_in_camera_m
                    .unwrap_or_else(|| panic!("{light:?} at {h} m: no tag"));
                let fix = cam.fix(tag, yaw);
                let err = (fix.offset_m[0] - off[0]).hypot(fix.offset_m[1] - off[1]);
                assert!(
                    err < 0.02,
                    "{light:?} at {h} m: fix {:?}, truth {off:?}",
                    fix.offset_m
                );
                assert!(
                    (fix.height_m - h).abs() < 0.05,
                    "{light:?} at {h} m: height {}",
                    fix.height_m
                );
            }
        }
    }

    /// Where the landing waits for its touchdown (and a decimetre lower,
    /// where PX4 SITL's height hold sagged to), the camera sees the whole
    /// tag at night across the descent's cone: the wait height is set by
    /// this, and a tag lost there costs a climb and a new descent.
    #[test]
    fn the_tag_stays_in_view_where_the_landing_waits_to_touch_down() {
        let (farm, pad) = paper_farm();
        let Some(mut cam) = camera(&farm, LightKind::Night) else {
            return;
        };
        let cfg = guard_core::landing::LandingConfig::default();
        let wait = cfg.wait_height_m();
        for h in [wait, wait - 0.1] {
            // The descent's cone at this height, and a little more.
            let cone = cfg.cone_base_m + cfg.cone_slope * h + 0.02;
            for (dx, dy) in [
                (0.0, 0.0),
                (cone, 0.0),
                (0.0, cone),
                (-cone, 0.0),
                (0.0, -cone),
            ] {
                let seen = frame(&mut cam, DVec3::new(pad.x - dx, pad.y - dy, h), 0.3);
                assert!(
                    seen.tag_in_camera_m.is_some(),
                    "at {h:.2} m, {dx:.3}, {dy:.3} m off the tag: not seen"
                );
            }
        }
    }

    /// The frame rate is capped by the flight's clock, not the wall's: at
    /// a speed factor the landing gets its frames a simulated second.
    #[test]
    fn frames_are_capped_by_the_flights_clock() {
        let (farm, pad) = paper_farm();
        let Some(mut cam) = camera(&farm, LightKind::Night) else {
            return;
        };
        let p = DVec3::new(pad.x, pad.y, 1.0);
        let _ = frame(&mut cam, p, 0.0);
        let last = cam.last.expect("a frame was asked for");
        // However long the wall waits, 50 ms of the flight's clock is too soon.
        std::thread::sleep(std::time::Duration::from_millis(150));
        assert!(!cam.request(Timestamp(last.0 + 50_000), p, 0.0));
        // 100 ms of it is not, however little of the wall's has passed.
        assert!(cam.request(Timestamp(last.0 + 100_000), p, 0.0));
        // A new flight's clock, earlier than the last, is not "too soon".
        while cam.poll().is_none() {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(cam.request(Timestamp(0), p, 0.0));
    }

    const SIM: Intrinsics = Intrinsics {
        width_px: 640,
        height_px: 480,
        hfov_deg: 70.0,
    };
}
