//! The flight controller's own side, as PX4 does it with the parameters of
//! the scenario's `[px4]` section: its mode (reported to the mission as
//! `Input::Autopilot` whenever it changes and the link is up), and its
//! failsafes. A lost companion link holds after `COM_OF_LOSS_T`, then
//! takes `COM_OBL_RC_ACT` after `COM_FAIL_ACT_T`; a lost GPS leaves no
//! position after `EKF2_NOAID_TOUT` and descends blind where it is; the
//! battery failsafe returns or lands at `BAT_CRIT_THR` and lands at
//! `BAT_EMERGEN_THR` (`COM_LOW_BAT_ACT`). Its return climbs to
//! `RTL_RETURN_ALT`, flies straight home and lands. The referee checks
//! these flights like any other. It executes; it never decides for GUARD.
//!
//! Simplifications: no pilot or ground station (they are not faults); a
//! blind descent does not drift; the position-loss failsafe waits for no
//! hold (PX4 cannot hold without a position).

use super::*;
use guard_core::mission::{AutopilotMode, AutopilotStatus, TakeoverCause};

/// What the flight controller is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fc {
    pub mode: AutopilotMode,
    pub failsafe: bool,
    /// The cause its messages would name.
    pub cause: Option<TakeoverCause>,
}

impl Fc {
    pub(super) const GROUND: Fc = Fc {
        mode: AutopilotMode::Hold,
        failsafe: false,
        cause: None,
    };
}

/// A failsafe action that waits out `COM_FAIL_ACT_T` in hold first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Delayed {
    Return,
    Land,
}

impl World<'_> {
    /// Sets the flight controller's mode and tells the mission when the
    /// link is up (and the mode changed since it last heard).
    pub(super) fn fc_set(&mut self, d: usize, fc: Fc) {
        self.drones[d].fc = fc;
        self.fc_report(d);
    }

    pub(super) fn fc_report(&mut self, d: usize) {
        let fc = self.drones[d].fc;
        let dr = &self.drones[d];
        if !dr.link_up || dr.fc_reported == Some((fc.mode, fc.failsafe)) {
            return;
        }
        self.drones[d].fc_reported = Some((fc.mode, fc.failsafe));
        let detail = format!(
            "{:?}{}",
            fc.mode,
            if fc.failsafe { ", failsafe" } else { "" }
        );
        self.deliver(
            d,
            Input::Autopilot(AutopilotStatus {
                mode: fc.mode,
                failsafe: fc.failsafe,
                armed: self.drones[d].armed,
                cause: fc.cause,
                detail,
            }),
        );
    }

    fn fc_log(&mut self, d: usize, action: &str, param: &str) {
        let e = WorldEvent::Autopilot {
            action: action.into(),
            parameter: param.into(),
        };
        self.log.world(self.now, d + 1, &e);
    }

    /// The flight controller takes the vehicle: it stops, and flies its
    /// own way from here on (commands are refused until GUARD engages).
    fn fc_take(&mut self, d: usize, fc: Fc) {
        self.settle(d);
        let dr = &mut self.drones[d];
        dr.seq = None;
        dr.fc_gen += 1;
        dr.autonomous = Some(VecDeque::new());
        if dr.motion != VMotion::Ground {
            self.hover(d);
        }
        self.fc_set(d, fc);
    }

    /// The companion's setpoints stopped `COM_OF_LOSS_T` ago.
    pub(super) fn offboard_lost(&mut self, d: usize, g: u32) {
        let dr = &self.drones[d];
        if dr.link_up || dr.link_gen != g || dr.motion == VMotion::Ground {
            return;
        }
        if dr.fc.mode != AutopilotMode::Guided {
            return;
        }
        let act = self.sc.px4.com_obl_rc_act;
        let hold = Fc {
            mode: AutopilotMode::Hold,
            failsafe: true,
            cause: None,
        };
        self.fc_take(d, hold);
        match act {
            3 | 4 => {
                self.fc_log(d, "offboard lost: hold, then its action", "COM_OBL_RC_ACT");
                let what = if act == 3 {
                    Delayed::Return
                } else {
                    Delayed::Land
                };
                let g = self.drones[d].fc_gen;
                let t = self.now + Duration::from_secs_f64(self.sc.px4.com_fail_act_t);
                self.push(t, Ev::FcDelayed(d, g, what));
            }
            _ => {
                // Position, altitude and stabilized need a pilot's sticks:
                // without them PX4 falls back to hold.
                self.fc_log(d, "offboard lost: hold", "COM_OBL_RC_ACT");
                self.drones[d].fc.failsafe = false;
            }
        }
    }

    /// The link is back: a failsafe still in its delay is called off, and
    /// the mission hears what the flight controller is doing.
    pub(super) fn fc_link_restored(&mut self, d: usize) {
        let dr = &mut self.drones[d];
        let delayed = dr.fc.mode == AutopilotMode::Hold
            && dr.fc.failsafe
            && dr.fc.cause.is_none()
            && !dr.gps_lost;
        if delayed {
            // The condition cleared within COM_FAIL_ACT_T: back to offboard.
            dr.fc_gen += 1;
            dr.autonomous = None;
            dr.fc = Fc {
                mode: AutopilotMode::Guided,
                failsafe: false,
                cause: None,
            };
            self.fc_log(
                d,
                "offboard back within the delay: failsafe called off",
                "COM_FAIL_ACT_T",
            );
        }
        if self.drones[d].fc.mode != AutopilotMode::Guided || self.drones[d].fc_reported.is_some() {
            self.fc_report(d);
        }
    }

    pub(super) fn fc_delayed(&mut self, d: usize, g: u32, what: Delayed) {
        if self.drones[d].fc_gen != g || self.drones[d].motion == VMotion::Ground {
            return;
        }
        let cause = self.drones[d].fc.cause;
        match what {
            Delayed::Return => self.fc_return(d, cause),
            Delayed::Land => self.fc_land(d, cause),
        }
    }

    /// PX4's return: climb to `RTL_RETURN_ALT`, straight home, land.
    pub(super) fn fc_return(&mut self, d: usize, cause: Option<TakeoverCause>) {
        self.fc_take(
            d,
            Fc {
                mode: AutopilotMode::Return,
                failsafe: cause != Some(TakeoverCause::Refused),
                cause,
            },
        );
        self.fc_log(d, "return", "RTL_RETURN_ALT");
        let station = self.drones[d].station;
        self.drones[d].autonomous = Some(VecDeque::from([station]));
        let alt = self.sc.px4.rtl_return_alt;
        if self.drones[d].pos.z < alt - 0.01 {
            self.start_vertical(d, alt);
        } else {
            let v = self.sc.px4.mpc_xy_cruise;
            self.drones[d].autonomous = Some(VecDeque::new());
            self.start_cruise(d, station, v);
        }
    }

    /// PX4's landing where it is.
    pub(super) fn fc_land(&mut self, d: usize, cause: Option<TakeoverCause>) {
        self.fc_take(
            d,
            Fc {
                mode: AutopilotMode::Land,
                failsafe: true,
                cause,
            },
        );
        self.fc_log(d, "land where it is", "COM_LOW_BAT_ACT / EKF2_NOAID_TOUT");
        self.drones[d].autonomous = Some(VecDeque::new());
        self.start_vertical(d, 0.0);
    }

    /// The GPS has been gone for `EKF2_NOAID_TOUT`: no position.
    pub(super) fn position_lost(&mut self, d: usize, g: u32) {
        let dr = &self.drones[d];
        if !dr.gps_lost || dr.gps_gen != g || dr.motion == VMotion::Ground {
            return;
        }
        if dr.fc.mode == AutopilotMode::Land {
            return;
        }
        self.fc_log(d, "position lost: blind descent", "EKF2_NOAID_TOUT");
        self.fc_land(d, None);
    }

    /// The pack crossed a threshold in flight (`COM_LOW_BAT_ACT`).
    pub(super) fn battery_failsafe(&mut self, d: usize) {
        if self.drones[d].motion == VMotion::Ground {
            return;
        }
        let p = self.sc.px4.clone();
        let soc = self.drones[d].pack.soc_min();
        let level = if soc <= p.bat_emergen_thr {
            2
        } else if soc <= p.bat_crit_thr {
            1
        } else {
            0
        };
        if level <= self.drones[d].bat_level {
            return;
        }
        self.drones[d].bat_level = level;
        let mode = self.drones[d].fc.mode;
        let cause = Some(TakeoverCause::LowBattery);
        match (p.com_low_bat_act, level) {
            (3, 1) if mode != AutopilotMode::Return && mode != AutopilotMode::Land => {
                self.fc_log(d, "battery critical: return", "COM_LOW_BAT_ACT");
                self.fc_return(d, cause);
            }
            (2 | 3, _) if mode != AutopilotMode::Land => {
                self.fc_log(d, "battery low: land", "COM_LOW_BAT_ACT");
                self.fc_land(d, cause);
            }
            _ => {}
        }
    }

    /// The mission asks to take control back (holding only).
    pub(super) fn fc_engage(&mut self, d: usize, seq: u32) {
        let dr = &self.drones[d];
        if dr.motion == VMotion::Ground || dr.fc.mode != AutopilotMode::Hold || dr.gps_lost {
            let reason = format!("cannot engage in {:?}", dr.fc.mode);
            self.deliver(d, Input::Rejected { seq, reason });
            return;
        }
        self.settle(d);
        let dr = &mut self.drones[d];
        dr.fc_gen += 1;
        dr.autonomous = None;
        self.hover(d);
        self.fc_set(
            d,
            Fc {
                mode: AutopilotMode::Guided,
                failsafe: false,
                cause: None,
            },
        );
        self.deliver(d, Input::Reached { seq });
    }

    /// The mission asks for the flight controller's own return.
    pub(super) fn fc_return_asked(&mut self, d: usize, seq: u32) {
        if self.drones[d].motion == VMotion::Ground {
            let reason = "on the ground".into();
            self.deliver(d, Input::Rejected { seq, reason });
            return;
        }
        if self.drones[d].fc.mode != AutopilotMode::Return {
            let cause = self.drones[d].fc.cause;
            self.fc_return(d, cause);
            self.drones[d].fc.failsafe = false;
        }
        self.deliver(d, Input::Reached { seq });
    }

    /// A drone the flight controller put down away from its pad: the
    /// farmer carries it back at noon.
    pub(super) fn carry_back(&mut self, d: usize) {
        let away = self.drones[d].put_down || self.drones[d].beside_dock;
        if !away || self.drones[d].motion != VMotion::Ground {
            return;
        }
        let dr = &mut self.drones[d];
        dr.put_down = false;
        dr.beside_dock = false;
        dr.pos = DVec3::new(dr.station.x, dr.station.y, 0.0);
        dr.contact_mohm = (!dr.contact_fault).then_some(self.sc.dock.contact_mohm_mean);
        let e = WorldEvent::CarriedBack {};
        self.log.world(self.now, d + 1, &e);
        if self.drones[d].link_up {
            let t = self.telemetry(d);
            self.deliver(d, Input::Telemetry(t));
            self.deliver(d, Input::OperatorResume);
            self.report_dock(d);
        }
    }
}

impl World<'_> {
    /// The flight controller reached a point of its own route: on to the
    /// next, land at the end of a return, or keep holding.
    pub(super) fn fc_next_leg(&mut self, d: usize) {
        let next = self.drones[d]
            .autonomous
            .as_mut()
            .and_then(|r| r.pop_front());
        match (next, self.drones[d].fc.mode) {
            (Some(p), _) => {
                let v = self.sc.px4.mpc_xy_cruise;
                self.start_cruise(d, p, v);
            }
            (None, AutopilotMode::Return | AutopilotMode::Land) => self.start_vertical(d, 0.0),
            (None, _) => {}
        }
    }
}
