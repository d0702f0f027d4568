//! The shield: the safety rules that act before the policy (energy for the
//! next leg and the way home, weather, dawn, degraded GPS, a silent
//! detector) and the start of a return home. It never asks the policy.

use super::*;

impl<P: Policy> Mission<P> {
    /// A reason to go home now that no policy may override.
    pub(super) fn shield(&self, now: Timestamp) -> Option<ReturnReason> {
        if self.operator_stop {
            return Some(ReturnReason::Operator);
        }
        if !self.weather_ok() {
            return Some(ReturnReason::Weather);
        }
        if self.detector_fault
            && now.since(self.detector_seen)
                > Duration::from_secs_f64(2.0 * self.cfg.detector_timeout_s)
        {
            return Some(ReturnReason::Detector);
        }
        if let Some(since) = self.gps_bad_since
            && now.since(since) > Duration::from_secs_f64(self.cfg.gps_hold_s)
        {
            return Some(ReturnReason::Gps);
        }
        match self.window {
            Some((dusk, dawn)) if now >= dusk => {
                let need = self.home_time_s(self.at) + self.cfg.dawn_margin_s;
                (now + Duration::from_secs_f64(need) >= dawn).then_some(ReturnReason::Dawn)
            }
            _ => Some(ReturnReason::Dawn),
        }
    }

    pub(super) fn weather_ok(&self) -> bool {
        self.weather.wind_mps <= self.cfg.max_wind_mps
            && self.weather.rain_mm_h <= self.cfg.max_rain_mm_h
    }

    pub(super) fn start_return(&mut self, now: Timestamp, reason: ReturnReason) {
        if matches!(self.activity, Activity::Return(_)) {
            return;
        }
        self.end_deterrence(now, DeterOutcome::Aborted);
        let home_kj = self
            .home_from(self.target.unwrap_or(self.at))
            .unwrap_or(f64::INFINITY);
        self.events.push_back(Event::Returning {
            reason,
            home_kj,
            energy_left_kj: self.charge.energy_left_kj(),
        });
        self.activity = Activity::Return(reason);
        self.replan = true;
        self.route.clear();
        if self.target.is_none() && !self.holding {
            self.advance(now);
        }
    }

    pub(super) fn hover_energy_check(&mut self, now: Timestamp) {
        if self.phase != Phase::Airborne || self.target.is_some() {
            return;
        }
        if matches!(self.activity, Activity::Deter { .. }) {
            let home = self.home_from(self.at).unwrap_or(f64::INFINITY);
            if !self.charge.can_afford(self.contingency_kj(), home) {
                self.start_return(now, ReturnReason::Battery);
            }
        }
    }
}
