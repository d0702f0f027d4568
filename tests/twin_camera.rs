//! Camera frames of a twin run, rendered: the twin hands every sensing
//! frame (true pose, light, deer) to a tap, and `guard-render` draws it. A
//! deer the twin puts in the middle of the image shows up there in the
//! rendered labels, and tapping never changes the run.
//!
//! Needs a graphics adapter; without one the rendering half says why and
//! passes, unless GUARD_REQUIRE_RENDER=1 (the test command sets it).

mod common;

use common::paper_farm;
use glam::DVec3;
use guard_core::camera::Camera;
use guard_core::plan::plan;
use guard_core::time::Date;
use guard_render::{Deer, Light, LightKind, Renderer, Style};
use guard_twin::sensing::Light as TwinLight;
use guard_twin::{CameraMoment, RunConfig, Scenario, World};
use std::cell::RefCell;

fn night(tap: bool) -> (String, Vec<CameraMoment>) {
    let farm = paper_farm();
    let sc = Scenario::default();
    let p = plan(&farm, &sc.plan).expect("plan");
    let cfg = RunConfig {
        from: "2025-06-10".parse::<Date>().expect("date"),
        to: "2025-06-12".parse::<Date>().expect("date"),
        seed: 3,
        with_drones: true,
        trace_night: None,
        keep_log: false,
        record_missions: false,
    };
    let seen = RefCell::new(Vec::new());
    let mut w = World::new(&farm, &p, &sc, cfg).expect("world");
    if tap {
        w = w.on_camera_frame(|m| {
            if !m.deer.is_empty() {
                seen.borrow_mut().push(m.clone());
            }
        });
    }
    let sha = w.run().log_sha256;
    (sha, seen.into_inner())
}

/// The renderer's deer for a twin moment.
fn deer_of(m: &CameraMoment) -> Vec<Deer> {
    m.deer
        .iter()
        .map(|d| Deer::doe(d.position_m, d.heading_rad, d.moving, d.fleeing))
        .collect()
}

fn light_of(l: TwinLight) -> Light {
    Light::nominal(match l {
        TwinLight::Day => LightKind::Day,
        TwinLight::Dusk => LightKind::Dusk,
        TwinLight::Night => LightKind::Night,
    })
}

#[test]
fn twin_frames_render_with_the_deer_where_the_twin_puts_them() {
    let (plain, _) = night(false);
    let (tapped, moments) = night(true);
    assert_eq!(plain, tapped, "tapping the camera changed the run");
    assert!(
        !moments.is_empty(),
        "no frame with deer in three June nights"
    );
    let r = match Renderer::new(guard_core::camera::Intrinsics::default()) {
        Ok(r) => r,
        Err(e) => {
            assert!(
                std::env::var("GUARD_REQUIRE_RENDER").is_err(),
                "no renderer: {e}"
            );
            eprintln!("skipped rendering: {e}");
            return;
        }
    };
    let farm = paper_farm();
    // No crop, so nothing the twin does not know about hides a deer.
    let model = r.load_farm(
        &farm,
        &Style {
            crop_share: 0.0,
            ..Style::default()
        },
    );
    let mut checked = 0;
    for m in &moments {
        let cam = Camera::new(r.intrinsics(), &m.pose);
        // Deer the twin puts well inside the image.
        let inside: Vec<usize> = (0..m.deer.len())
            .filter(|&k| {
                let p = m.deer[k].position_m;
                cam.project(DVec3::new(p[0], p[1], 0.6))
                    .is_some_and(|(px, _)| {
                        (80.0..560.0).contains(&px[0]) && (80.0..560.0).contains(&px[1])
                    })
            })
            .collect();
        if inside.is_empty() {
            continue;
        }
        let deer = deer_of(m);
        let frame = r
            .render(&model, &deer, &m.pose, &light_of(m.light))
            .expect("frame");
        for k in inside {
            let p = m.deer[k].position_m;
            let (px, _) = cam.project(DVec3::new(p[0], p[1], 0.6)).expect("in front");
            if let Some(l) = frame.labels.iter().find(|l| l.index == k) {
                let b = l.box_px.map(f64::from);
                assert!(
                    px[0] >= b[0] - 2.0
                        && px[0] <= b[2] + 2.0
                        && px[1] >= b[1] - 2.0
                        && px[1] <= b[3] + 2.0,
                    "deer {k} at {px:?} outside its rendered box {b:?}"
                );
                checked += 1;
            }
        }
        if checked >= 5 {
            break;
        }
    }
    eprintln!(
        "{checked} twin deer found in their rendered boxes ({} frames with deer)",
        moments.len()
    );
    assert!(checked > 0, "no twin deer found in a rendered frame");
}
