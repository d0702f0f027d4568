//! The dock's balance charger: constant current, then constant voltage with
//! cell balancing, until the current falls below the cut-off; it pauses
//! itself when the pack is too warm and resumes when it has cooled, and it
//! refuses to start without good contacts (< 50 milliohm).

use crate::battery::{Pack, ocv};
use guard_core::mission::ChargerState;

/// The charger.
#[derive(Debug, Clone)]
pub struct Charger {
    /// State.
    pub state: ChargerState,
    /// Charge put in this session, Ah.
    pub session_ah: f64,
    /// The charger is broken (an injected fault): it faults when started.
    pub broken: bool,
}

impl Default for Charger {
    fn default() -> Self {
        Charger {
            state: ChargerState::Idle,
            session_ah: 0.0,
            broken: false,
        }
    }
}

impl Charger {
    /// Start a session (only with contacts and a closed fuse).
    pub fn start(&mut self, pack: &Pack, contacts_ok: bool) {
        if self.broken {
            self.state = ChargerState::Fault;
            return;
        }
        if !contacts_ok || pack.fuse_open {
            self.state = ChargerState::Idle;
            return;
        }
        self.session_ah = 0.0;
        self.state = ChargerState::ConstantCurrent;
    }

    /// Stop.
    pub fn stop(&mut self) {
        if self.state != ChargerState::Fault {
            self.state = ChargerState::Idle;
        }
    }

    /// Whether a session is under way (charging or paused).
    pub fn active(&self) -> bool {
        matches!(
            self.state,
            ChargerState::ConstantCurrent
                | ChargerState::ConstantVoltage
                | ChargerState::PausedOverTemperature
        )
    }

    /// Advance `dt_s` seconds; `contact_mohm` adds to the charge path.
    pub fn step(&mut self, pack: &mut Pack, contact_mohm: f64, dt_s: f64) {
        let m = pack.model().clone();
        if pack.fuse_open {
            if self.active() {
                self.state = ChargerState::Fault;
            }
            pack.rest(dt_s);
            return;
        }
        if self.broken && self.active() {
            self.state = ChargerState::Fault;
        }
        match self.state {
            ChargerState::PausedOverTemperature => {
                pack.rest(dt_s);
                if pack.temperature_c <= m.charge_resume_c {
                    self.state = ChargerState::ConstantCurrent;
                }
            }
            ChargerState::ConstantCurrent | ChargerState::ConstantVoltage => {
                if pack.temperature_c >= m.charge_pause_c {
                    self.state = ChargerState::PausedOverTemperature;
                    pack.rest(dt_s);
                    return;
                }
                let r_cell = (m.cell_resistance_mohm + contact_mohm / f64::from(m.cells)) / 1000.0;
                let max_ocv = pack
                    .cells
                    .iter()
                    .map(|c| ocv(c.soc))
                    .fold(f64::NEG_INFINITY, f64::max);
                let mut i = m.charge_current_a;
                if self.state == ChargerState::ConstantCurrent
                    && max_ocv + i * r_cell >= m.cv_cell_v
                {
                    self.state = ChargerState::ConstantVoltage;
                }
                let mut bleed = vec![0.0; pack.cells.len()];
                if self.state == ChargerState::ConstantVoltage {
                    i = ((m.cv_cell_v - max_ocv) / r_cell).clamp(0.0, m.charge_current_a);
                    let low = pack.soc_min();
                    for (k, c) in pack.cells.iter().enumerate() {
                        if c.soc > low + 0.002 {
                            bleed[k] = m.balance_current_a.min(i);
                        }
                    }
                    let balanced = bleed.iter().all(|b| *b == 0.0);
                    if i < m.cutoff_current_a && balanced {
                        self.state = ChargerState::Complete;
                        pack.rest(dt_s);
                        return;
                    }
                    // Top off the balancing with the bleed current alone.
                    i = i.max(m.balance_current_a.min(m.cutoff_current_a));
                }
                pack.charge(i, &bleed, dt_s);
                self.session_ah += i * dt_s / 3600.0;
            }
            _ => pack.rest(dt_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Rand, Stream};
    use crate::scenario::BatteryModel;

    #[test]
    fn cc_then_cv_fills_a_pack_in_about_an_hour() {
        let m = BatteryModel::default();
        let mut p = Pack::new(&m, &mut Rand::new(3, Stream::Battery.id(0)));
        for c in &mut p.cells {
            c.soc = 0.2;
        }
        p.cells[2].soc = 0.23;
        let mut ch = Charger::default();
        ch.start(&p, true);
        let mut t = 0.0;
        let mut saw_cv = false;
        while ch.state != ChargerState::Complete && t < 4.0 * 3600.0 {
            ch.step(&mut p, 20.0, m.charger_tick_s);
            saw_cv |= ch.state == ChargerState::ConstantVoltage;
            t += m.charger_tick_s;
        }
        assert_eq!(ch.state, ChargerState::Complete);
        assert!(saw_cv);
        assert!(p.soc_min() > 0.97, "{}", p.soc_min());
        let spread = p.cells.iter().map(|c| c.soc).fold(0.0, f64::max) - p.soc_min();
        assert!(spread < 0.01, "balanced: {spread}");
        // 0.8 x 7.5 Ah at 6 A is an hour of CC, plus the CV tail, which
        // here also bleeds off the 3 % the third cell was ahead (0.3 A).
        assert!((3300.0..7200.0).contains(&t), "{t} s");
    }

    #[test]
    fn a_hot_pack_pauses_the_charge_and_no_contacts_no_charge() {
        let m = BatteryModel::default();
        let mut p = Pack::new(&m, &mut Rand::new(3, Stream::Battery.id(0)));
        let mut ch = Charger::default();
        ch.start(&p, false);
        assert_eq!(ch.state, ChargerState::Idle);
        p.temperature_c = 50.0;
        for c in &mut p.cells {
            c.soc = 0.5;
        }
        ch.start(&p, true);
        ch.step(&mut p, 20.0, 30.0);
        assert_eq!(ch.state, ChargerState::PausedOverTemperature);
        for _ in 0..200 {
            ch.step(&mut p, 20.0, 30.0);
        }
        assert_ne!(
            ch.state,
            ChargerState::PausedOverTemperature,
            "resumes once cool"
        );
    }
}
