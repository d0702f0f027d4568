//! The drone's senses: GPS quality (holding or going home when it
//! degrades, resuming when it is back) and the detector's heartbeat. It
//! decides only through the shield's rules.

use super::*;

impl<P: Policy> Mission<P> {
    pub(super) fn on_gps(&mut self, now: Timestamp, g: &GpsStatus) {
        let bad = !g.fix || g.eph_m.is_nan() || g.eph_m > self.cfg.max_gps_eph_m;
        if bad {
            self.last_gps_bad = Some(now);
        }
        if bad && self.gps_bad_since.is_none() {
            self.gps_bad_since = Some(now);
            self.events.push_back(Event::Fault {
                fault: Fault::GpsDegraded,
                detail: format!("fix {}, eph {:.1} m", g.fix, g.eph_m),
            });
            if self.phase == Phase::Airborne && self.target.is_some() && !self.holding {
                self.holding = true;
                self.events.push_back(Event::Holding {
                    fault: Fault::GpsDegraded,
                });
                let seq = self.next_seq();
                self.send_vehicle(now, Command::Hold { seq }, 0.0);
            }
        } else if !bad && self.gps_bad_since.is_some() {
            self.gps_bad_since = None;
            self.events.push_back(Event::Cleared {
                fault: Fault::GpsDegraded,
            });
            self.resume_from_hold(now);
        }
    }

    pub(super) fn resume_from_hold(&mut self, now: Timestamp) {
        if !self.holding {
            return;
        }
        self.holding = false;
        match self.target {
            // The rest of the segment it was on: a part of a safe segment.
            Some(p) => self.goto(now, p),
            None => self.advance(now),
        }
    }

    /// No frames for `detector_timeout_s`: a fault, and the detector is
    /// restarted (once, until it is heard again).
    pub(super) fn detector_silent(&mut self) {
        if self.detector_fault || !self.cfg.require_detector {
            return;
        }
        self.detector_fault = true;
        self.events.push_back(Event::Fault {
            fault: Fault::DetectorSilent,
            detail: format!(
                "no frames for {:.0} s; restarting it",
                self.cfg.detector_timeout_s
            ),
        });
        self.commands.push_back(Command::Detector { on: false });
        self.commands.push_back(Command::Detector { on: true });
    }

    pub(super) fn on_detector_alive(&mut self, now: Timestamp) {
        self.detector_seen = now;
        if self.detector_fault {
            self.detector_fault = false;
            self.events.push_back(Event::Cleared {
                fault: Fault::DetectorSilent,
            });
        }
    }
}
