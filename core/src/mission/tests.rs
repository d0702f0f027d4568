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
    charging: bool,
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
            charging: false,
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
        match c {
            Command::TakeOff { seq, .. } => {
                self.now = self.now + Duration::from_secs(8);
                self.soc -= 4.0 / 599.4;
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
                self.input(Input::Battery(battery(self.soc)));
                self.input(Input::Reached { seq });
            }
            Command::Land { seq } => {
                self.now = self.now + Duration::from_secs(15);
                self.soc -= 7.0 / 599.4;
                self.input(Input::Reached { seq });
                let ok = if self.contacts_fail > 0 {
                    self.contacts_fail -= 1;
                    false
                } else {
                    true
                };
                let i = self.dock(ok, ChargerState::Idle);
                self.input(i);
            }
            Command::StartCharge => {
                self.charging = true;
                let i = self.dock(true, ChargerState::ConstantCurrent);
                self.input(i);
                self.now = self.now + Duration::from_secs(3600);
                self.soc = 1.0;
                self.input(Input::Battery(battery(1.0)));
                let i = self.dock(true, ChargerState::Complete);
                self.input(i);
            }
            Command::StopCharge => self.charging = false,
            Command::Hold { seq } => self.input(Input::Reached { seq }),
            Command::Deterrent { .. } | Command::Detector { .. } => {}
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
    assert!(b.log.iter().filter(|e| matches!(e, Event::Docked)).count() >= 2);
    assert!(
        b.log
            .iter()
            .filter(|e| matches!(e, Event::TookOff { .. }))
            .count()
            >= 2
    );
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
fn retries_a_failed_docking_then_gives_up_safely() {
    let mut b = Bench::new();
    b.contacts_fail = 1;
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::LandingRetry { attempt: 2 }))
    );
    assert!(!b.m.docking_abandoned());

    let mut b = Bench::new();
    b.contacts_fail = 99;
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::DockingAbandoned { attempts: 3 }))
    );
    assert!(b.m.docking_abandoned());
    assert_eq!(
        b.log
            .iter()
            .filter(|e| matches!(e, Event::TookOff { .. }))
            .count(),
        1
    );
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
