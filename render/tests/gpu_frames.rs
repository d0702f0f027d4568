//! Frames on a real adapter (Mesa's software Vulkan where there is no GPU):
//! same scene twice gives the same bytes, labels are the boxes of the id
//! mask's pixels, a deer lands where the core's camera model puts it, and a
//! night frame from a low camera is exposed as a camera trap would.
//!
//! Without any graphics adapter these tests say why and pass, unless
//! `GUARD_REQUIRE_RENDER=1` (the test command sets it: CI installs the
//! drivers, so there they must run).

use glam::DVec3;
use guard_core::camera::{Camera, CameraPose, Intrinsics};
use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;
use guard_render::dataset::{Spec, shot};
use guard_render::mesh::{Class, Id};
use guard_render::{Deer, DeerPose, Light, LightKind, Renderer, Style};

fn farm() -> Farm {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/farms/guard-paper.geojson"
    ))
    .expect("fixture");
    parse_farm(&text).expect("farm")
}

fn renderer() -> Option<Renderer> {
    match Renderer::new(Intrinsics::default()) {
        Ok(r) => Some(r),
        Err(e) => {
            if std::env::var("GUARD_REQUIRE_RENDER").is_ok_and(|v| v == "1") {
                panic!("GUARD_REQUIRE_RENDER=1 but no renderer: {e}");
            }
            eprintln!("skipped: {e}");
            None
        }
    }
}

#[test]
fn same_scene_same_bytes() {
    let Some(r) = renderer() else { return };
    let f = farm();
    let spec = Spec::new(10, 7, LightKind::ALL.to_vec());
    for i in [0, 3, 5] {
        let s = shot(&f, &spec, r.intrinsics(), i);
        let m = r.load_farm(&f, &s.style);
        let a = r.render(&m, &s.deer, &s.pose, &s.light).expect("frame");
        // A second renderer and a second upload: nothing carried over.
        let r2 = renderer().expect("adapter");
        let m2 = r2.load_farm(&f, &s.style);
        let b = r2.render(&m2, &s.deer, &s.pose, &s.light).expect("frame");
        assert!(a.rgb == b.rgb, "image {i}: colour differs");
        assert!(a.ids == b.ids, "image {i}: ids differ");
        assert!(a.depth == b.depth, "image {i}: depth differs");
        assert_eq!(a.labels, b.labels);
    }
}

#[test]
fn labels_are_the_boxes_of_the_visible_pixels() {
    let Some(r) = renderer() else { return };
    let f = farm();
    let spec = Spec::new(40, 11, LightKind::ALL.to_vec());
    let mut checked = 0;
    for i in 0..40 {
        let s = shot(&f, &spec, r.intrinsics(), i);
        if s.deer.is_empty() {
            continue;
        }
        let m = r.load_farm(&f, &s.style);
        let frame = r.render(&m, &s.deer, &s.pose, &s.light).expect("frame");
        // Recompute every deer's box from the id mask, independently.
        for (k, _) in s.deer.iter().enumerate() {
            let want = Id::new(Class::Deer, k as u32 + 1).0;
            let mut b = [u32::MAX, u32::MAX, 0, 0];
            let mut n = 0;
            for (p, id) in frame.ids.iter().enumerate() {
                if *id == want {
                    let (x, y) = (p as u32 % frame.width, p as u32 / frame.width);
                    b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
                    n += 1;
                }
            }
            let label = frame.labels.iter().find(|l| l.index == k);
            match label {
                None => assert_eq!(n, 0, "image {i} deer {k}: pixels but no label"),
                Some(l) => {
                    assert_eq!(l.box_px, b, "image {i} deer {k}");
                    assert_eq!(l.visible_px, n);
                    assert!(l.visible_fraction > 0.0 && l.visible_fraction <= 1.0);
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 20, "only {checked} deer checked");
}

#[test]
fn a_deer_lands_where_the_camera_model_says() {
    let Some(r) = renderer() else { return };
    let f = farm();
    let style = Style {
        crop_share: 0.0,
        ..Style::default()
    };
    let m = r.load_farm(&f, &style);
    for (pitch_deg, yaw) in [(-90.0f64, 0.3f64), (-60.0, 1.2), (-45.0, 4.0)] {
        let pose = CameraPose {
            position_m: [120.0, 100.0, 15.0],
            yaw_rad: yaw,
            pitch_rad: pitch_deg.to_radians(),
        };
        let cam = Camera::new(r.intrinsics(), &pose);
        let ground = cam.ground_point([350.0, 400.0]).expect("ground");
        let deer = Deer {
            position_m: [ground.x, ground.y],
            heading_rad: 0.0,
            pose: DeerPose::Standing,
            scale: 1.0,
            coat: 0.2,
            shade: 1.0,
            stride: 0.0,
        };
        let frame = r
            .render(&m, &[deer], &pose, &Light::nominal(LightKind::Day))
            .expect("frame");
        let l = frame.labels.first().expect("the deer is seen");
        let b = l.box_px.map(f64::from);
        let want = cam
            .box_of(ground, deer.length_m(), deer.height_m())
            .expect("in front");
        // The rendered deer lies inside the box of its bounding volume...
        assert!(
            b[0] >= want[0] - 1.0
                && b[1] >= want[1] - 1.0
                && b[2] <= want[2] + 1.0
                && b[3] <= want[3] + 1.0,
            "pitch {pitch_deg}: rendered {b:?} outside projected {want:?}"
        );
        // ...and the point between its hooves projects inside its box.
        let (px, depth) = cam
            .project(ground + DVec3::new(0.0, 0.0, 0.6))
            .expect("in front");
        assert!(
            px[0] >= b[0] && px[0] <= b[2] && px[1] >= b[1] && px[1] <= b[3],
            "pitch {pitch_deg}"
        );
        // Depth under the deer's box centre is the model's depth to within
        // the animal's size.
        let (cx, cy) = (
            ((b[0] + b[2]) / 2.0) as usize,
            ((b[1] + b[3]) / 2.0) as usize,
        );
        let d = f64::from(frame.depth[cy * frame.width as usize + cx]);
        assert!(
            (d - depth).abs() < 1.5,
            "pitch {pitch_deg}: depth {d} vs {depth}"
        );
    }
}

/// Share of a frame's pixels at or near white.
fn saturated(rgb: &[u8]) -> f64 {
    rgb.chunks_exact(3).filter(|p| p[0] >= 250).count() as f64 / (rgb.len() / 3) as f64
}

#[test]
fn night_from_a_low_camera_is_exposed_like_a_camera_trap() {
    let Some(r) = renderer() else { return };
    let farm = farm();
    let mut spec = Spec::new(12, 31, vec![LightKind::Night]);
    spec.views = vec![guard_render::dataset::View::Ground];
    let (mut darkened, mut over) = (0, 0);
    for i in 0..spec.n {
        let s = shot(&farm, &spec, r.intrinsics(), i);
        let m = r.load_farm(&farm, &s.style);
        let plain = r
            .render_with_others(&m, &s.deer, &s.others, &s.pose, &s.light)
            .expect("frame");
        let exposed = guard_render::dataset::render_exposed(&r, &m, &s).expect("frame");
        // Exposure changes how faint a deer is, never where it is.
        let geometry = |f: &guard_render::frame::Frame| -> Vec<_> {
            f.labels
                .iter()
                .map(|l| (l.index, l.box_px, l.visible_px, l.alone_px))
                .collect()
        };
        assert_eq!(
            geometry(&plain),
            geometry(&exposed),
            "exposure moved a label"
        );
        let (p, e) = (saturated(&plain.rgb), saturated(&exposed.rgb));
        if p <= 0.05 {
            assert_eq!(
                plain.rgb, exposed.rgb,
                "shot {i}: a well-exposed frame changed"
            );
        } else {
            assert!(e < p, "shot {i}: {e} saturated after, {p} before");
            darkened += 1;
        }
        // Only a wall or trunk at the lens stays white after three tries.
        over += usize::from(e > 0.05);
    }
    assert!(
        darkened >= 2,
        "only {darkened} of 12 night frames needed it"
    );
    assert!(over <= 2, "{over} of 12 frames still over 5 % saturated");
}
