//! Mission unit tests with a scripted vehicle that does what it is told at
//! once (the twin is the full driver; these pin the state machine).

use super::*;
use crate::farm::{Boundary, Station, StationId};
use crate::geo::{LatLon, LocalFrame};
use crate::plan::airspace::Clearance;
use crate::plan::energy::LinearEnergyModel;
use crate::time::Timestamp;

fn farm() -> Farm {
    let outer = vec![
        DVec2::new(0.0, 0.0),
        DVec2::new(120.0, 0.0),
        DVec2::new(120.0, 80.0),
        DVec2::new(0.0, 80.0),
    ];
    Farm::new(
        "test".into(),
        LocalFrame::new(LatLon {
            lat_deg: 44.9,
            lon_deg: -93.2,
        }),
        Boundary {
            outer,
            holes: vec![],
        },
        vec![],
        vec![],
        vec![],
        vec![Station {
            id: StationId("dock".into()),
            position: DVec2::new(10.0, 10.0),
        }],
    )
    .expect("farm")
}

fn assignment() -> Assignment {
    Assignment {
        drone: 1,
        station_m: DVec2::new(10.0, 10.0),
        altitude_m: 15.0,
        tour_m: vec![
            DVec2::new(30.0, 20.0),
            DVec2::new(90.0, 20.0),
            DVec2::new(90.0, 60.0),
            DVec2::new(30.0, 60.0),
        ],
        others_m: vec![],
        clearance: Clearance {
            horizontal_m: 3.0,
            vertical_m: 10.0,
        },
        boundary_margin_m: 2.0,
        energy: LinearEnergyModel::default(),
    }
}

/// A vehicle that does everything at once; energy by the planner's model.
struct Bench {
    m: Mission,
    now: Timestamp,
    pos: DVec2,
    soc: f64,
    log: Vec<Event>,
    contacts_fail: u32,
    /// Landings after which the contacts close but measure 80 mOhm.
    contacts_high: u32,
    /// Landings that end before the vehicle stops answering them (the
    /// next is left under way).
    lands_before_hang: Option<u32>,
    charging: bool,
    /// Every command, with its time.
    cmds: Vec<(Timestamp, Command)>,
    /// PX4 has the vehicle: vehicle commands do nothing.
    px4_has_it: bool,
    /// Answer `Engage` (else refuse it) and `GoTo` (else refuse it).
    engage_ok: bool,
    goto_ok: bool,
    takeoff_ok: bool,
    /// Take-offs answered before every later one is refused.
    takeoffs_before_refusal: Option<u32>,
    /// The dock's charger never charges (contacts close, it stays idle).
    charger_dead: bool,
    /// Telemetry says armed with every pack reading in flight (and never
    /// says disarmed: PX4's last word before it landed).
    armed_telemetry: bool,
}

impl Bench {
    fn new() -> Bench {
        Bench::with(MissionConfig::default(), 8 * 3600)
    }

    fn with(cfg: MissionConfig, window_s: i64) -> Bench {
        let mut b = Bench {
            m: Mission::new(&farm(), assignment(), cfg).expect("mission"),
            now: Timestamp(1_000_000_000_000),
            pos: DVec2::new(10.0, 10.0),
            soc: 1.0,
            log: Vec::new(),
            contacts_fail: 0,
            contacts_high: 0,
            lands_before_hang: None,
            charging: false,
            cmds: Vec::new(),
            px4_has_it: false,
            engage_ok: true,
            goto_ok: true,
            takeoff_ok: true,
            takeoffs_before_refusal: None,
            charger_dead: false,
            armed_telemetry: false,
        };
        let dusk = b.now + Duration::from_secs(60);
        let dawn = dusk + Duration::from_secs(window_s);
        b.input(Input::Battery(battery(1.0)));
        b.input(Input::PatrolWindow { dusk, dawn });
        b
    }

    fn input(&mut self, i: Input) {
        self.m.handle_input(self.now, i);
    }

    fn dock(&self, contacts_ok: bool, charger: ChargerState) -> Input {
        Input::Dock(DockStatus {
            contacts_ok,
            contact_resistance_mohm: contacts_ok.then_some(20.0),
            charger,
            pack_temperature_c: 25.0,
            thermal_fuse_open: false,
            session_ah: 5.0,
        })
    }

    /// Run until `until`, executing commands as they come.
    fn run(&mut self, until: Timestamp) {
        let mut guard = 0;
        while self.now < until && guard < 200_000 {
            guard += 1;
            while let Some(e) = self.m.poll_event() {
                self.log.push(e);
            }
            if let Some(c) = self.m.poll_command() {
                self.exec(c);
                continue;
            }
            match self.m.poll_timeout() {
                Some(t) if t <= until => {
                    self.now = self.now.max(t);
                    self.m.handle_timeout(self.now);
                }
                _ => self.now = until,
            }
        }
        while let Some(e) = self.m.poll_event() {
            self.log.push(e);
        }
    }

    fn exec(&mut self, c: Command) {
        let kj = LinearEnergyModel::default();
        self.cmds.push((self.now, c.clone()));
        let vehicle = matches!(
            c,
            Command::TakeOff { .. }
                | Command::GoTo { .. }
                | Command::Hold { .. }
                | Command::Land { .. }
        );
        if self.px4_has_it && vehicle {
            return;
        }
        if let (Command::TakeOff { .. }, Some(n)) = (&c, &mut self.takeoffs_before_refusal) {
            if *n == 0 {
                self.takeoff_ok = false;
            } else {
                *n -= 1;
            }
        }
        match c {
            Command::TakeOff { seq, .. } if !self.takeoff_ok => {
                let reason = "ARM_DISARM: TEMPORARILY_REJECTED".into();
                self.input(Input::Rejected { seq, reason });
            }
            Command::GoTo { seq, .. } if !self.goto_ok => {
                let reason = "DO_SET_MODE: TEMPORARILY_REJECTED".into();
                self.input(Input::Rejected { seq, reason });
            }
            Command::TakeOff { seq, .. } => {
                self.now = self.now + Duration::from_secs(8);
                self.soc -= 4.0 / 599.4;
                self.telemetry_in_flight();
                self.input(Input::Battery(battery(self.soc)));
                self.input(Input::Reached { seq });
            }
            Command::GoTo {
                seq,
                target_m,
                speed_mps,
            } => {
                let t = DVec2::new(target_m[0], target_m[1]);
                let d = self.pos.distance(t);
                self.now = self.now + Duration::from_secs_f64(d / speed_mps);
                self.soc -= (kj.segment_kj(d) + kj.turn_kj(90.0)) / 599.4;
                self.pos = t;
                self.telemetry_in_flight();
                self.input(Input::Battery(battery(self.soc)));
                self.input(Input::Reached { seq });
            }
            Command::Land { .. } if self.lands_before_hang == Some(0) => {}
            Command::Land { seq } => {
                if let Some(n) = &mut self.lands_before_hang {
                    *n -= 1;
                }
                self.now = self.now + Duration::from_secs(15);
                self.soc -= 7.0 / 599.4;
                self.input(Input::Reached { seq });
                let ok = if self.contacts_fail > 0 {
                    self.contacts_fail -= 1;
                    false
                } else {
                    true
                };
                let mut i = self.dock(ok, ChargerState::Idle);
                if self.contacts_high > 0 {
                    self.contacts_high -= 1;
                    if let Input::Dock(d) = &mut i {
                        d.contact_resistance_mohm = Some(80.0);
                    }
                }
                self.input(i);
            }
            Command::StartCharge if self.charger_dead => {}
            Command::StartCharge => {
                self.charging = true;
                let i = self.dock(true, ChargerState::ConstantCurrent);
                self.input(i);
                // A full pack's charge ends at once, as a balance
                // charger's does; any other takes an hour.
                let hours = if self.soc >= 0.999 { 0.0 } else { 1.0 };
                self.now = self.now + Duration::from_secs_f64(3600.0 * hours + 10.0);
                self.soc = 1.0;
                self.input(Input::Battery(battery(1.0)));
                let i = self.dock(true, ChargerState::Complete);
                self.input(i);
            }
            Command::StopCharge => self.charging = false,
            Command::Hold { seq } => self.input(Input::Reached { seq }),
            Command::Engage { seq } if self.engage_ok => {
                self.px4_has_it = false;
                self.input(Input::Reached { seq });
            }
            Command::Engage { seq } => {
                let reason = "DO_SET_MODE: DENIED".into();
                self.input(Input::Rejected { seq, reason });
            }
            Command::ReturnHome { seq } => self.input(Input::Reached { seq }),
            Command::Deterrent { .. } | Command::Detector { .. } | Command::Release => {}
        }
    }

    /// Telemetry from the air (armed), when the bench sends it.
    fn telemetry_in_flight(&mut self) {
        if self.armed_telemetry {
            self.input(Input::Telemetry(Telemetry {
                position_m: [self.pos.x, self.pos.y, 15.0],
                armed: true,
                landed: LandedState::InAir,
            }));
        }
    }
}

fn battery(soc: f64) -> BatteryStatus {
    BatteryStatus {
        soc,
        voltage_v: 22.2,
        current_a: 20.0,
        temperature_c: 25.0,
    }
}

#[test]
fn patrols_returns_on_reserve_charges_and_resumes_where_it_left() {
    let mut b = Bench::new();
    let end = b.now + Duration::from_secs(5 * 3600);
    b.run(end);
    let returns: Vec<_> = b
        .log
        .iter()
        .filter_map(|e| match e {
            Event::Returning { reason, .. } => Some(*reason),
            _ => None,
        })
        .collect();
    assert!(returns.contains(&ReturnReason::Battery), "{returns:?}");
    assert!(b.count(|e| matches!(e, Event::Docked)) >= 2);
    assert!(b.count(|e| matches!(e, Event::TookOff { .. })) >= 2);
    assert!(b.m.laps() > 10);
    // Never landed below the reserve (15 %), and never flew on a low pack.
    assert!(b.soc > 0.15, "soc {}", b.soc);
}

#[test]
fn goes_home_before_dawn_and_stays() {
    // A 9-minute night: one sortie, shorter than the pack allows.
    let cfg = MissionConfig {
        min_sortie_s: 60.0,
        ..MissionConfig::default()
    };
    let mut b = Bench::with(cfg, 9 * 60);
    let end = b.now + Duration::from_secs(3600);
    b.run(end);
    let last_return = b.log.iter().rev().find_map(|e| match e {
        Event::Returning { reason, .. } => Some(*reason),
        _ => None,
    });
    assert_eq!(last_return, Some(ReturnReason::Dawn), "{:#?}", b.log);
    assert_eq!(b.m.flight_status(), FlightStatus::Docked);
}

#[test]
fn no_take_off_in_high_wind() {
    let mut b = Bench::new();
    b.input(Input::Weather(Weather {
        wind_mps: 14.0,
        rain_mm_h: 0.0,
    }));
    let end = b.now + Duration::from_secs(3600);
    b.run(end);
    assert!(!b.log.iter().any(|e| matches!(e, Event::TookOff { .. })));
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::NoGo { reason } if reason.contains("wind")))
    );
}

#[test]
fn bad_config_names_the_field() {
    let cfg = MissionConfig {
        cruise_speed_mps: -1.0,
        ..MissionConfig::default()
    };
    let e = Mission::new(&farm(), assignment(), cfg)
        .err()
        .expect("error");
    assert!(e.to_string().contains("cruise_speed_mps"), "{e}");
}

#[test]
fn a_camera_no_pinhole_can_be_is_refused() {
    let mut wide = MissionConfig::default();
    wide.camera.hfov_deg = 180.0;
    let mut empty = MissionConfig::default();
    empty.camera.width_px = 0;
    for (cfg, field) in [(wide, "camera.hfov_deg"), (empty, "camera.width_px")] {
        let e = Mission::new(&farm(), assignment(), cfg)
            .err()
            .expect("error");
        assert!(e.to_string().contains(field), "{e}");
    }
}

fn autopilot(mode: AutopilotMode, failsafe: bool) -> Input {
    Input::Autopilot(AutopilotStatus {
        mode,
        failsafe,
        armed: true,
        cause: None,
        detail: format!("{mode:?}"),
    })
}

fn telemetry_at(p: DVec2, on_ground: bool) -> Input {
    Input::Telemetry(Telemetry {
        position_m: [p.x, p.y, if on_ground { 0.0 } else { 15.0 }],
        armed: !on_ground,
        landed: if on_ground {
            LandedState::OnGround
        } else {
            LandedState::InAir
        },
    })
}

impl Bench {
    /// Flying the tour, 10 minutes after dusk.
    fn patrolling() -> Bench {
        let mut b = Bench::new();
        let t = b.now + Duration::from_secs(600);
        b.run(t);
        assert_eq!(b.m.flight_status(), FlightStatus::Patrolling);
        b.input(autopilot(AutopilotMode::Guided, false));
        b
    }

    /// The events so far that `f` picks.
    fn count(&self, f: impl Fn(&Event) -> bool) -> usize {
        self.log.iter().filter(|e| f(e)).count()
    }

    fn takeovers(&self) -> Vec<(TakeoverCause, TakeoverAnswer)> {
        self.log
            .iter()
            .filter_map(|e| match e {
                Event::Takeover { cause, answer, .. } => Some((*cause, *answer)),
                _ => None,
            })
            .collect()
    }

    fn commands_since(&self, t: Timestamp) -> Vec<Command> {
        self.cmds
            .iter()
            .filter(|(s, _)| *s >= t)
            .map(|(_, c)| c.clone())
            .collect()
    }
}

fn flies(c: &Command) -> bool {
    matches!(
        c,
        Command::TakeOff { .. }
            | Command::GoTo { .. }
            | Command::Engage { .. }
            | Command::Hold { .. }
    )
}

#[test]
fn a_paused_patrol_hovers_until_resumed_and_still_goes_home_on_its_reserve() {
    let cfg = MissionConfig {
        require_detector: false,
        ..MissionConfig::default()
    };
    let mut b = Bench::with(cfg, 8 * 3600);
    b.run(b.now + Duration::from_secs(200));
    assert_eq!(b.m.flight_status(), FlightStatus::Patrolling);
    b.input(Input::OperatorPause);
    // The segment under way ends; then no further go-to for ten minutes.
    b.run(b.now + Duration::from_secs(60));
    let n = b.cmds.len();
    let paused_at = b.pos;
    b.run(b.now + Duration::from_secs(600));
    let later: Vec<_> = b.cmds[n..].iter().map(|(_, c)| c.clone()).collect();
    assert!(later.iter().all(|c| !flies(c)), "{later:?}");
    assert_eq!(b.pos, paused_at);
    let v = b.m.view();
    assert!(v.paused && v.status == FlightStatus::Patrolling, "{v:?}");
    assert!(b.log.contains(&Event::Paused));
    // Resumed: it flies on.
    b.input(Input::OperatorResume);
    b.run(b.now + Duration::from_secs(60));
    assert!(b.log.contains(&Event::Resumed));
    assert!(b.cmds[n..].iter().any(|(_, c)| flies(c)));
    assert!(!b.m.view().paused);
    // Paused again on a draining pack: the reserve still sends it home.
    b.input(Input::OperatorPause);
    b.run(b.now + Duration::from_secs(60));
    b.soc = 0.2;
    b.input(Input::Battery(battery(0.2)));
    b.run(b.now + Duration::from_secs(30));
    let returned = b.log.iter().rev().find_map(|e| match e {
        Event::Returning { reason, .. } => Some(*reason),
        _ => None,
    });
    assert_eq!(returned, Some(ReturnReason::Battery), "{:#?}", b.log);
    b.run(b.now + Duration::from_secs(7200));
    // Docked, and it does not take off again while paused.
    assert_eq!(b.m.flight_status(), FlightStatus::Docked);
    let take_offs = b.count(|e| matches!(e, Event::TookOff { .. }));
    assert_eq!(take_offs, 1);
}

#[test]
fn a_recorded_mission_replays_to_the_same_outputs_and_a_changed_input_is_found() {
    use super::record::{Call, Record, replay};
    // Recorded from its first input.
    let mut b = Bench::new();
    b.m = Mission::new(&farm(), assignment(), MissionConfig::default()).expect("mission");
    b.m.record(true);
    let dusk = b.now + Duration::from_secs(60);
    b.input(Input::Battery(battery(1.0)));
    b.input(Input::PatrolWindow {
        dusk,
        dawn: dusk + Duration::from_secs(8 * 3600),
    });
    b.run(b.now + Duration::from_secs(3 * 3600));
    let mut recs = Vec::new();
    while let Some(r) = b.m.poll_record() {
        recs.push(r);
    }
    let calls = recs.iter().filter(|r| matches!(r, Record::Call(_))).count();
    assert!(calls > 100, "{calls} calls");
    let same = replay(&farm(), assignment(), MissionConfig::default(), &recs).expect("replay");
    assert_eq!(same.divergence, None, "{same:?}");
    assert_eq!(same.calls, calls);
    assert!(same.commands > 20 && same.events > 20, "{same:?}");
    // A pack reported much lower half way: the mission goes home sooner.
    let k = recs
        .iter()
        .enumerate()
        .filter(|(_, r)| {
            matches!(
                r,
                Record::Call(Call::Input {
                    input: Input::Battery(_),
                    ..
                })
            )
        })
        .map(|(k, _)| k)
        .nth(40)
        .expect("a battery report");
    let mut changed = recs.clone();
    if let Record::Call(Call::Input {
        input: Input::Battery(bat),
        ..
    }) = &mut changed[k]
    {
        bat.soc = 0.16;
    }
    let d = replay(&farm(), assignment(), MissionConfig::default(), &changed)
        .expect("replay")
        .divergence
        .expect("the change is seen");
    let call_k = recs[..k]
        .iter()
        .filter(|r| matches!(r, Record::Call(_)))
        .count();
    assert!(
        d.after_call >= call_k,
        "{d:?} before the change at {call_k}"
    );
    assert!(d.recorded.is_some() || d.replayed.is_some());
}

mod clutter;
mod docking;
mod startup;
mod takeover;
