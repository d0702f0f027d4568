//! The mission's deadlines, in one place (after quinn-proto's `Timer`).
//!
//! Each [`Timer`] names one deadline and [`Mission::deadline`] derives it
//! from the state, so a deadline can never be left set after what it
//! guarded is gone: `poll_timeout` is their minimum, and `handle_timeout`
//! goes through them in [`Timer::ALL`]'s order. It never acts: what a due
//! timer does lives with its concern (commands, dock, autopilot, health,
//! deter, patrol).
//!
//! Two kinds of timer: those that fire (their handler runs only once the
//! deadline is reached) and those that wake (the mission re-checks the
//! rules that depend on time, which are the same rules whatever woke it, so
//! a spurious call changes nothing the next due one would not).

use super::*;

/// One of the mission's deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Timer {
    /// Fires: the vehicle has not answered the command in flight (sent
    /// again, or given up after `command_retries`).
    Command,
    /// Fires: ask the dock to charge again.
    ChargeRetry,
    /// Fires: a takeover's answer is due (re-engage once, or ask the
    /// flight controller to return).
    Takeover,
    /// Fires: the detector has been silent for `detector_timeout_s`: it is
    /// restarted.
    DetectorSilent,
    /// Wakes: still silent after twice that, the shield sends the drone home.
    DetectorDead,
    /// Wakes: GPS degraded for `gps_hold_s`; a drone holding finishes its
    /// segment and goes home (acted on after the deterrence rules).
    GpsHold,
    /// Wakes: a paused patrol checks the safety rules again.
    PauseCheck,
    /// Wakes: a deterrence has lasted `deter_max_s`.
    DeterLimit,
    /// Wakes: the chased herd's track expires (the herd is lost).
    HerdLost,
    /// Wakes: dawn, less the way home and the margin, ends a deterrence.
    DeterDawn,
    /// Wakes: dusk, the night's first take-off.
    Dusk,
    /// Wakes: a take-off the policy or the vehicle put off is tried again.
    TakeoffRetry,
}

impl Timer {
    /// Every timer, in the order `handle_timeout` takes them.
    pub(super) const ALL: [Timer; 12] = [
        Timer::Command,
        Timer::ChargeRetry,
        Timer::Takeover,
        Timer::DetectorSilent,
        Timer::DetectorDead,
        Timer::GpsHold,
        Timer::PauseCheck,
        Timer::DeterLimit,
        Timer::HerdLost,
        Timer::DeterDawn,
        Timer::Dusk,
        Timer::TakeoffRetry,
    ];
}

impl<P: Policy> Mission<P> {
    /// When `timer` is due, if it is set in this state.
    pub(super) fn deadline(&self, timer: Timer) -> Option<Timestamp> {
        let secs = Duration::from_secs_f64;
        let airborne = self.phase == Phase::Airborne;
        let docked = self.phase == Phase::Docked;
        let deter = match self.activity {
            Activity::Deter { since, track, .. } if airborne => Some((since, track)),
            _ => None,
        };
        match timer {
            Timer::Command => self.pending.as_ref().map(|p| p.deadline),
            Timer::ChargeRetry => self.charge_retry_at.filter(|_| docked),
            Timer::Takeover => {
                if self.phase == Phase::Yielded {
                    self.takeover_due()
                } else {
                    None
                }
            }
            Timer::DetectorSilent => {
                airborne.then(|| self.detector_seen + secs(self.cfg.detector_timeout_s))
            }
            Timer::DetectorDead => (airborne && self.detector_fault)
                .then(|| self.detector_seen + secs(2.0 * self.cfg.detector_timeout_s)),
            Timer::GpsHold => self
                .gps_bad_since
                .filter(|_| airborne)
                .map(|s| s + secs(self.cfg.gps_hold_s)),
            Timer::PauseCheck => self.pause_check.filter(|_| airborne && self.paused),
            Timer::DeterLimit => deter.map(|(since, _)| since + secs(self.cfg.deter_max_s)),
            Timer::HerdLost => deter
                .and_then(|(_, track)| self.tracker.get(track))
                .map(|t| t.last_seen + secs(self.cfg.tracker.max_age_s) + Duration(1)),
            Timer::DeterDawn => deter
                .and(self.window)
                .map(|(_, dawn)| dawn - secs(self.home_time_s(self.at) + self.cfg.dawn_margin_s)),
            Timer::Dusk => self.window.filter(|_| docked).map(|(dusk, _)| dusk),
            Timer::TakeoffRetry => self.takeoff_retry_at.filter(|_| docked),
        }
    }

    /// Whether `timer` is set and due at `now`.
    pub(super) fn expired(&self, timer: Timer, now: Timestamp) -> bool {
        self.deadline(timer).is_some_and(|d| now >= d)
    }

    /// A due timer that fires; the ones that wake do nothing here.
    pub(super) fn on_timer(&mut self, timer: Timer, now: Timestamp) {
        match timer {
            Timer::Command => self.command_overdue(now),
            Timer::ChargeRetry => self.start_charge(now),
            Timer::Takeover => {
                if self.pending.is_none() {
                    self.takeover_timeout(now)
                }
            }
            Timer::DetectorSilent => self.detector_silent(),
            Timer::DetectorDead
            | Timer::GpsHold
            | Timer::PauseCheck
            | Timer::DeterLimit
            | Timer::HerdLost
            | Timer::DeterDawn
            | Timer::Dusk
            | Timer::TakeoffRetry => {}
        }
    }

    /// What any timeout re-checks, after the timers that fired: tracks
    /// expire, a deterrence's rules and the shield, the GPS hold's end,
    /// the next segment, and the take-off.
    pub(super) fn recheck(&mut self, now: Timestamp) {
        if self.phase == Phase::Airborne {
            self.tracker.expire(now);
            if let Activity::Deter { .. } = self.activity {
                if let Some(r) = self.shield(now) {
                    self.start_return(now, r);
                } else {
                    self.check_deterrence(now);
                }
            }
            if self.holding && self.expired(Timer::GpsHold, now) {
                // Waited long enough: finish the segment and go home.
                self.start_return(now, ReturnReason::Gps);
                self.resume_from_hold(now);
            }
            if self.target.is_none() && !self.holding && self.pending.is_none() {
                self.advance(now);
            }
        }
        self.try_take_off(now);
    }
}
