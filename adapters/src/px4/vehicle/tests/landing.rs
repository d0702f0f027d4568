//! The tag landing against a simulated vehicle and downward camera: a
//! physics loop of its own (velocity lag, an estimate biased against the
//! truth, PX4's land detector), and a camera whose fixes come at a rate
//! and this late, as a rendered frame's do.

use super::*;
use guard_core::landing::ServoConfig;
use std::collections::VecDeque;

/// How a simulated precision landing ended.
struct Landed {
    /// NAV_LANDs sent.
    lands: usize,
    /// Where the vehicle came down (or was when NAV_LAND went).
    at: DVec3,
    /// The core was told the landing is done.
    reached: bool,
    log: Vec<String>,
    /// The horizontal velocity commanded while the vehicle sat on the
    /// pad, before PX4 disarmed.
    on_pad: Vec<DVec2>,
}

/// The downward camera's fixes: one every `every_s`, each reaching the
/// adapter `late_s` after its frame was taken (and showing the tag from
/// where the vehicle was then).
#[derive(Clone, Copy)]
struct Camera {
    every_s: f64,
    late_s: f64,
}

/// This machine's rendered camera at speed factor 1-2: a frame every
/// 0.1 s, 0.1 s late.
const CAMERA: Camera = Camera {
    every_s: 0.1,
    late_s: 0.1,
};

/// How long the simulated vehicle takes to follow a velocity command (a
/// first-order lag), s.
const LAG_S: f64 = 0.25;

/// Whether the rendered downward camera (`src/sim_camera.rs`: 640 x 480
/// px, 70 degrees across, 0.1 m above the skids) sees the whole 16 cm tag
/// `offset_m` from under it at `height_m` above the pad, whichever way
/// the vehicle faces: within the narrower half of its view, less half the
/// tag. Its detector finds no tag with a corner outside the frame.
fn in_view(height_m: f64, offset_m: DVec2) -> bool {
    let half_m = (height_m + 0.1) * (35f64.to_radians().tan() * 480.0 / 640.0);
    height_m < 4.0 && offset_m.abs().max_element() + 0.08 <= half_m
}

/// A vehicle landed on a tag 0.3 m east of where its GPS puts the pad:
/// it follows position setpoints at up to 1 m/s, and velocity setpoints
/// in an estimate whose velocity is biased against the truth by a slow
/// swing of `bias_mps` (as PX4 SITL's is), its position estimate the
/// truth; on the ground, told to go down, it disarms a second later
/// (PX4's land detector). `see(height)` says whether the camera finds
/// the tag.
fn precision_landing(see: impl Fn(f64) -> bool, bias_mps: f64) -> Landed {
    landing_seen_by(CAMERA, LAG_S, |h, _| see(h), bias_mps, 0.0)
}

/// [`precision_landing`] with `camera`'s fixes, a vehicle that follows
/// velocity commands `lag_s` late, `see(height, offset)`: whether the
/// camera finds the tag `offset` from under the vehicle, and the servo's
/// `damping_s`.
fn landing_seen_by(
    camera: Camera,
    lag_s: f64,
    see: impl Fn(f64, DVec2) -> bool,
    bias_mps: f64,
    damping_s: f64,
) -> Landed {
    let mut c = cfg();
    c.precision = Some(Precision {
        landing: LandingConfig {
            servo: ServoConfig {
                damping_s,
                ..ServoConfig::default()
            },
            ..LandingConfig::default()
        },
        divert_offset_m: DVec2::new(3.0, 0.0),
        trace: false,
    });
    let tag = c.station_m + DVec2::new(0.3, 0.0);
    // Over the pad at 15 m (PX4 local: north 0, east 0).
    let mut v = flying(c, 0.0, 0.0);
    v.handle_command(t(0.0), &Command::Land { seq: 9 });
    let mut p = DVec3::new(100.0, 50.0, 15.0);
    let mut out = Landed {
        lands: 0,
        at: p,
        reached: false,
        log: Vec::new(),
        on_pad: Vec::new(),
    };
    let mut est_v = DVec3::ZERO;
    let mut pushing_since = None;
    // Where the vehicle was, for the frame the next fix comes from.
    let mut past: VecDeque<(f64, DVec3)> = VecDeque::new();
    let mut next_fix = camera.late_s;
    for k in 1..4000 {
        let secs = f64::from(k) * 0.05;
        let now = t(secs);
        let bias = DVec3::new((secs / 1.3).sin(), (secs / 1.7).cos(), 0.0) * bias_mps;
        match (v.velocity, v.setpoint) {
            (Some(cmd), _) => {
                est_v += (cmd - est_v) * (0.05 / lag_s).min(1.0);
                let step = (est_v - bias) * 0.05;
                // On the pad, it does not slide (SIH's ground holds it).
                p += if p.z <= 0.0 {
                    DVec3::new(0.0, 0.0, step.z)
                } else {
                    step
                };
            }
            (None, Some(sp)) => {
                let step = (sp - p).clamp_length_max(0.05);
                p += step;
                est_v = step / 0.05 + bias;
            }
            _ => est_v = bias,
        }
        p.z = p.z.max(0.0);
        let [n, e, dn] = farm_to_ned(DVec2::new(100.0, 50.0), p);
        let [vn, ve, vd] = farm_velocity_to_ned(est_v);
        v.handle_message(
            now,
            1,
            &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                x: n,
                y: e,
                z: dn,
                vx: vn,
                vy: ve,
                vz: vd,
                ..Default::default()
            }),
        );
        past.push_back((secs, p));
        while past.len() > 1 && past[1].0 <= secs - camera.late_s {
            past.pop_front();
        }
        if secs + 1e-9 >= next_fix {
            next_fix += camera.every_s;
            let (taken, then) = past[0];
            let o = tag - then.truncate();
            if v.wants_tag() && see(then.z, o) {
                v.tag_fix(
                    t(taken),
                    TagFix {
                        offset_m: [o.x, o.y],
                        height_m: then.z,
                        age_s: 0.0,
                    },
                );
            }
        }
        v.handle_timeout(now);
        if p.z <= 0.0
            && let Some(c) = v.velocity
        {
            out.on_pad.push(c.truncate());
        }
        let (msgs, inputs) = drain(&mut v);
        for m in msgs {
            if matches!(&m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_LAND && c.confirmation == 0)
            {
                out.lands += 1;
                out.at = p;
            }
        }
        out.log.extend(std::iter::from_fn(|| v.poll_log()));
        if out.lands > 0 {
            break;
        }
        if inputs
            .iter()
            .any(|i| matches!(i, Input::Reached { seq: 9 }))
        {
            out.reached = true;
            break;
        }
        let pushing = p.z <= 0.0 && v.velocity.is_some_and(|c| c.z < -0.5);
        pushing_since = if pushing {
            pushing_since.or(Some(secs))
        } else {
            None
        };
        if pushing_since.is_some_and(|s0| secs - s0 >= 1.0) {
            out.at = p;
            v.handle_message(
                now,
                1,
                &heartbeat(u32::from(px4_mode::OFFBOARD) << 16, false),
            );
            v.handle_message(
                now,
                1,
                &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                    vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state: MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                }),
            );
        }
    }
    out
}

#[test]
fn a_precision_landing_steers_onto_the_tag_and_touches_down_under_offboard() {
    for bias in [0.0, 0.4] {
        let l = precision_landing(|h| h < 4.0, bias);
        assert!(l.reached, "bias {bias}: {:?}", l.log);
        assert_eq!(l.lands, 0, "no NAV_LAND: {:?}", l.log);
        let tag = DVec2::new(100.3, 50.0);
        let off = l.at.truncate().distance(tag);
        assert!(
            off < 0.05,
            "bias {bias}: down {off:.3} m from the tag; {:?}",
            l.log
        );
        assert!(
            l.log.iter().any(|x| x.contains("touching down 0.0")),
            "{:?}",
            l.log
        );
    }
}

/// PX4's local position every 20 ms where GUARD lands on the tag (the
/// servo's fits need the estimates), every 100 ms otherwise.
#[test]
fn the_local_position_comes_faster_for_a_precision_landing() {
    let interval = |precision: bool| {
        let mut c = cfg();
        if precision {
            c.precision = Some(Precision {
                landing: LandingConfig::default(),
                divert_offset_m: DVec2::new(3.0, 0.0),
                trace: false,
            });
        }
        let mut v = Px4Vehicle::new(c, t(0.0));
        let offboard = u32::from(px4_mode::OFFBOARD) << 16;
        v.handle_message(
            t(0.0),
            1,
            &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE),
        );
        let asked: Vec<f32> = drain(&mut v)
            .0
            .iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c)
                    if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL && c.param1 == 32.0 =>
                {
                    Some(c.param2)
                }
                _ => None,
            })
            .collect();
        asked
    };
    assert_eq!(interval(true), vec![20_000.0]);
    assert_eq!(interval(false), vec![100_000.0]);
}

/// On the pad the servo no longer steers: the touchdown holds the
/// correction it began with (the camera, too close to the tag, and
/// PX4's estimate meeting the ground would make any command of it).
#[test]
fn on_the_pad_the_touchdown_holds_what_it_began_with() {
    let l = precision_landing(|h| h < 4.0, 0.4);
    assert!(l.reached, "{:?}", l.log);
    assert!(
        l.on_pad.len() >= 5,
        "{} commands on the pad",
        l.on_pad.len()
    );
    // The first may still be the servo's, from just above the pad.
    let held = l.on_pad[l.on_pad.len() - 1];
    for c in &l.on_pad[2..] {
        assert!((*c - held).length() < 1e-9, "{:?}", l.on_pad);
    }
}

#[test]
fn a_tag_never_seen_ends_on_the_safe_spot_beside_the_dock() {
    let l = precision_landing(|_| false, 0.0);
    assert_eq!(l.lands, 1, "{:?}", l.log);
    assert!(
        l.at.truncate().distance(DVec2::new(103.0, 50.0)) < 0.31,
        "{:?}",
        l.at
    );
    assert!(
        l.log
            .iter()
            .any(|x| x.contains("safe spot beside the dock")),
        "{:?}",
        l.log
    );
    assert!(
        l.log.iter().filter(|x| x.contains("aborted")).count() >= 2,
        "{:?}",
        l.log
    );
}

/// PX4 SITL at speed factor 5 on this project's 2-core machine: the
/// rendered camera took 56 ms a frame, a fix every 0.28 simulated seconds,
/// each 0.28 s late. With windows set for a camera twice as quick, the
/// drone hovered centred over the tag with no fix ever fresh enough to
/// touch down on, three attempts, then landed beside the dock; the
/// camera's cadence now stretches them.
#[test]
fn a_slow_late_camera_still_lands_on_the_tag() {
    for (every_s, late_s) in [(0.28, 0.28), (0.35, 0.35)] {
        for bias in [0.0, 0.4] {
            let l = landing_seen_by(Camera { every_s, late_s }, LAG_S, |h, _| h < 4.0, bias, 0.0);
            let off = l.at.truncate().distance(DVec2::new(100.3, 50.0));
            assert!(
                l.reached && l.lands == 0 && off < 0.05,
                "a fix every {every_s} s, {late_s} s late, bias {bias}: reached {}, down {off:.3} m from the tag; {:?}",
                l.reached,
                l.log
            );
            assert!(!l.log.iter().any(|x| x.contains("aborted")), "{:?}", l.log);
        }
    }
}

/// PX4 SITL at speed factor 5 (2026-12-24): a fix every 0.28 s, as late,
/// PX4 following velocity commands about half a second late, and a
/// camera that finds no tag with a corner out of its view. The servo
/// swung the vehicle 0.1-0.2 m either side of the tag at 0.3-0.6 m, the
/// tag left the view, and attempts were lost. So here, undamped, with a
/// 0.4 m/s velocity bias: two attempts lost, then beside the dock; and a
/// quick camera over that autopilot came down 7.2 cm from the tag. The
/// servo damped by half a second (`damping_s`) keeps the tag in view and
/// docks within 5 cm in each.
#[test]
fn a_slow_camera_over_a_slow_autopilot_keeps_the_tag_in_view_when_damped() {
    let slow = Camera {
        every_s: 0.28,
        late_s: 0.28,
    };
    let undamped = landing_seen_by(slow, 0.5, in_view, 0.4, 0.0);
    assert!(
        !undamped.reached
            && undamped
                .log
                .iter()
                .filter(|x| x.contains("aborted"))
                .count()
                >= 2,
        "the bench no longer loses the tag undamped: {:?}",
        undamped.log
    );
    for (camera, lag_s) in [(CAMERA, LAG_S), (CAMERA, 0.5), (slow, LAG_S), (slow, 0.5)] {
        for bias in [0.0, 0.4] {
            let l = landing_seen_by(camera, lag_s, in_view, bias, 0.5);
            let off = l.at.truncate().distance(DVec2::new(100.3, 50.0));
            let aborts: Vec<&String> = l.log.iter().filter(|x| x.contains("aborted")).collect();
            assert!(
                l.reached && l.lands == 0 && off < 0.05 && aborts.is_empty(),
                "a fix every {} s, {} s late, lag {lag_s} s, bias {bias}: reached {}, down {off:.3} m from the tag, {aborts:?}",
                camera.every_s,
                camera.late_s,
                l.reached,
            );
        }
    }
}
