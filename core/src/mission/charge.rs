//! The charge manager: what the pack holds, what the way home costs, and
//! whether the drone may take off.
//!
//! The energy left is estimated from telemetry (the weakest cell's state of
//! charge times the pack's rated energy, less an estimation margin). The
//! return reserve is the energy of the actual safe path home under the
//! planner's energy model, plus landing, plus a fixed reserve of the pack.
//! A pack is "safe" only after a charge that completed normally; a charger
//! fault, an over-temperature pause or an open thermal fuse make it unsafe,
//! and an unsafe pack never flies. After a flight, a reading that rose
//! while nothing charged the pack is not believed for the take-off (see
//! [`ChargeManager::on_battery`]). Pure bookkeeping: no I/O.

use super::io::{BatteryStatus, ChargerState, DockStatus, Fault};
use serde::{Deserialize, Serialize};

/// The flight pack's rating.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PackSpec {
    /// Cells in series (the paper: 6).
    pub cells: u32,
    /// Capacity, ampere-hours (the paper charges at 0.8 C = 6 A, so 7.5 Ah).
    pub capacity_ah: f64,
    /// Nominal cell voltage, volts (LiPo: 3.7 V).
    pub nominal_cell_v: f64,
}

impl Default for PackSpec {
    fn default() -> Self {
        PackSpec {
            cells: 6,
            capacity_ah: 7.5,
            nominal_cell_v: 3.7,
        }
    }
}

impl PackSpec {
    /// Rated energy, kJ (6 x 3.7 V x 7.5 Ah = 166.5 Wh = 599.4 kJ).
    pub fn energy_kj(&self) -> f64 {
        f64::from(self.cells) * self.nominal_cell_v * self.capacity_ah * 3.6
    }
}

/// Charge-manager parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChargeConfig {
    /// Energy that must be left on landing, fraction of the rated energy
    /// (0.15: PX4's default low-battery threshold `BAT_LOW_THR`).
    pub reserve_fraction: f64,
    /// Allowance for the state-of-charge estimate's error, fraction of the
    /// rated energy (assumed).
    pub estimate_margin_fraction: f64,
    /// Least state of charge to take off with, unless the last charge
    /// completed. A charge may be cut short at this level: the balance
    /// charger's constant-current phase has no penalty for partial charges,
    /// and short sorties revisit the field more often (the README's
    /// `takeoff_soc` table: 0.6 against 0.95 finds 60 % more herds).
    pub takeoff_soc: f64,
    /// Largest pack temperature to take off with, degrees Celsius (assumed:
    /// LiPo makers' 45-60 C discharge limit, kept low).
    pub max_takeoff_temperature_c: f64,
    /// Seconds to wait after a charger fault before trying again.
    pub charger_retry_s: f64,
    /// Seconds the dock may take to start a charge it was asked for; still
    /// idle after that on good contacts (the command lost, or refused while
    /// the skids settled), it is asked again.
    pub charger_start_s: f64,
    /// Contacts that measure more than this are bad: no charge, the
    /// landing is tried again, milliohm (the paper: under 50).
    pub max_contact_mohm: f64,
}

impl Default for ChargeConfig {
    fn default() -> Self {
        ChargeConfig {
            reserve_fraction: 0.15,
            estimate_margin_fraction: 0.01,
            takeoff_soc: 0.6,
            max_takeoff_temperature_c: 45.0,
            charger_retry_s: 120.0,
            charger_start_s: 10.0,
            max_contact_mohm: 50.0,
        }
    }
}

/// Something the charge manager noticed in a dock report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChargeNote {
    /// A charge completed normally.
    Complete {
        /// Charge put in, ampere-hours.
        ah: f64,
    },
    /// A fault appeared.
    Fault(Fault),
    /// A fault cleared.
    Cleared(Fault),
}

/// The charge manager.
#[derive(Debug, Clone)]
pub struct ChargeManager {
    pack: PackSpec,
    cfg: ChargeConfig,
    soc: f64,
    temperature_c: f64,
    safe: bool,
    fuse_open: bool,
    charger: ChargerState,
    charged_ah_total: f64,
    session_open: bool,
    session_ah_seen: f64,
    sessions_completed: u32,
    /// The state of charge the take-off may count on after a landing: the
    /// last reading in flight, then the lowest reading since, until the
    /// charger charges (`None` otherwise: the pack is taken as it reads).
    credited_soc: Option<f64>,
    /// The last reading while airborne.
    flying_soc: Option<f64>,
}

impl ChargeManager {
    /// A manager for `pack`; `charged_safely` says whether the pack on board
    /// at start was charged safely (its state of charge comes with telemetry).
    pub fn new(pack: PackSpec, cfg: ChargeConfig, charged_safely: bool) -> Self {
        ChargeManager {
            pack,
            cfg,
            soc: 0.0,
            temperature_c: 20.0,
            safe: charged_safely,
            fuse_open: false,
            charger: ChargerState::Idle,
            charged_ah_total: 0.0,
            session_open: false,
            session_ah_seen: 0.0,
            sessions_completed: 0,
            credited_soc: None,
            flying_soc: None,
        }
    }

    /// Parameters.
    pub fn config(&self) -> &ChargeConfig {
        &self.cfg
    }

    /// Whether the dock's contacts are good enough to charge through: closed,
    /// and (where the dock measures it) under `max_contact_mohm`.
    pub fn contacts_good(&self, d: &DockStatus) -> bool {
        d.contacts_ok
            && d.contact_resistance_mohm
                .is_none_or(|r| r.is_finite() && r < self.cfg.max_contact_mohm)
    }

    /// Latest state of charge, 0..1.
    pub fn soc(&self) -> f64 {
        self.soc
    }

    /// Charger state last reported.
    pub fn charger(&self) -> ChargerState {
        self.charger
    }

    /// Whether the pack was charged safely and may fly.
    pub fn pack_safe(&self) -> bool {
        self.safe && !self.fuse_open
    }

    /// Whether the thermal fuse is open.
    pub fn fuse_open(&self) -> bool {
        self.fuse_open
    }

    /// Equivalent full cycles charged so far (every session's charge,
    /// completed or cut short for a take-off).
    pub fn cycles(&self) -> f64 {
        let open = if self.session_open {
            self.session_ah_seen
        } else {
            0.0
        };
        (self.charged_ah_total + open) / self.pack.capacity_ah
    }

    /// Charges completed normally.
    pub fn sessions_completed(&self) -> u32 {
        self.sessions_completed
    }

    /// Energy the pack holds by the estimate, kJ (never negative).
    pub fn energy_left_kj(&self) -> f64 {
        ((self.soc - self.cfg.estimate_margin_fraction) * self.pack.energy_kj()).max(0.0)
    }

    /// Energy that must remain on landing, kJ.
    pub fn reserve_kj(&self) -> f64 {
        self.cfg.reserve_fraction * self.pack.energy_kj()
    }

    /// Whether flying `leg_kj` and then `home_kj` (both from the planner's
    /// model, landing included) leaves at least the reserve.
    pub fn can_afford(&self, leg_kj: f64, home_kj: f64) -> bool {
        self.energy_left_kj() >= leg_kj + home_kj + self.reserve_kj()
    }

    /// A telemetry report of the pack; `airborne` says whether the drone
    /// was flying when it came.
    ///
    /// On the ground, a reading that rises while the charger is not
    /// charging is not credited to the take-off: a LiPo's voltage recovers
    /// once the load is gone, and PX4 re-estimates its state of charge from
    /// that voltage when it disarms, so a pack that landed on 50 % may read
    /// 60-75 % a moment later with nothing put in (PX4 SITL's simulated
    /// pack refilled outright, and `guard fly` took off again on it).
    pub fn on_battery(&mut self, b: &BatteryStatus, airborne: bool) {
        if b.soc.is_finite() {
            self.soc = b.soc.clamp(0.0, 1.0);
            if airborne {
                self.flying_soc = Some(self.soc);
                self.credited_soc = None;
            } else if let Some(c) = self.credited_soc {
                self.credited_soc = Some(c.min(self.soc));
            }
        }
        if b.temperature_c.is_finite() {
            self.temperature_c = b.temperature_c;
        }
    }

    /// The drone is down on its pad: from now until the charger charges,
    /// the take-off counts on no more than the pack read in flight.
    pub fn on_landed(&mut self) {
        if let Some(f) = self.flying_soc.take() {
            self.credited_soc = Some(f.min(self.soc));
        }
    }

    /// Whether the charger is putting charge in.
    fn charging(&self) -> bool {
        matches!(
            self.charger,
            ChargerState::ConstantCurrent | ChargerState::ConstantVoltage
        )
    }

    /// A dock report: updates the charger state and the pack's safety.
    pub fn on_dock(&mut self, d: &DockStatus) -> Vec<ChargeNote> {
        let mut notes = Vec::new();
        if d.pack_temperature_c.is_finite() {
            self.temperature_c = d.pack_temperature_c;
        }
        if d.thermal_fuse_open && !self.fuse_open {
            self.fuse_open = true;
            self.safe = false;
            notes.push(ChargeNote::Fault(Fault::ThermalFuse));
        }
        let active = matches!(
            d.charger,
            ChargerState::ConstantCurrent
                | ChargerState::ConstantVoltage
                | ChargerState::PausedOverTemperature
        );
        if active {
            self.session_open = true;
            self.session_ah_seen = d.session_ah.max(0.0);
        } else if self.session_open {
            self.session_open = false;
            self.charged_ah_total += d.session_ah.max(self.session_ah_seen).max(0.0);
        }
        let before = self.charger;
        if d.charger != before {
            match d.charger {
                ChargerState::Complete => {
                    self.safe = true;
                    self.sessions_completed += 1;
                    notes.push(ChargeNote::Complete { ah: d.session_ah });
                }
                ChargerState::Fault => {
                    self.safe = false;
                    notes.push(ChargeNote::Fault(Fault::Charger));
                }
                ChargerState::PausedOverTemperature => {
                    self.safe = false;
                    notes.push(ChargeNote::Fault(Fault::OverTemperature));
                }
                ChargerState::ConstantCurrent | ChargerState::ConstantVoltage => {
                    if before == ChargerState::PausedOverTemperature {
                        notes.push(ChargeNote::Cleared(Fault::OverTemperature));
                    }
                    if before == ChargerState::Fault {
                        notes.push(ChargeNote::Cleared(Fault::Charger));
                    }
                }
                ChargerState::Idle => {}
            }
            self.charger = d.charger;
        }
        if self.charging() || self.charger == ChargerState::Complete {
            // Charge going in: the readings are believed again.
            self.credited_soc = None;
        }
        notes
    }

    /// Go/no-go before take-off: `Err` says why not.
    pub fn go_no_go(&self) -> Result<(), String> {
        if self.fuse_open {
            return Err("the pack's thermal fuse is open: the pack must be replaced".into());
        }
        if !self.safe {
            return Err("the pack was not charged safely (charger fault or over-temperature since the last complete charge)".into());
        }
        let soc = self.credited_soc.unwrap_or(self.soc);
        if soc < self.cfg.takeoff_soc && self.charger != ChargerState::Complete {
            if self.charging() {
                return Err(format!("charging ({:.0} %)", self.soc * 100.0));
            }
            if soc < self.soc {
                return Err(format!(
                    "the pack reads {:.0} %, but nothing has charged it since it read {:.0} % in flight (a resting pack reads high): below the take-off level {:.0} %",
                    self.soc * 100.0,
                    soc * 100.0,
                    self.cfg.takeoff_soc * 100.0
                ));
            }
            return Err(format!(
                "state of charge {:.0} % is below the take-off level {:.0} %",
                self.soc * 100.0,
                self.cfg.takeoff_soc * 100.0
            ));
        }
        if self.temperature_c > self.cfg.max_takeoff_temperature_c {
            return Err(format!(
                "pack at {:.0} C is too warm to fly",
                self.temperature_c
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dock(charger: ChargerState) -> DockStatus {
        DockStatus {
            contacts_ok: true,
            contact_resistance_mohm: Some(20.0),
            charger,
            pack_temperature_c: 25.0,
            thermal_fuse_open: false,
            session_ah: 6.0,
        }
    }

    fn battery(soc: f64) -> BatteryStatus {
        BatteryStatus {
            soc,
            voltage_v: 24.0,
            current_a: 0.0,
            temperature_c: 25.0,
        }
    }

    #[test]
    fn an_unsafe_charge_grounds_the_pack_until_a_clean_one() {
        let mut c = ChargeManager::new(PackSpec::default(), ChargeConfig::default(), true);
        c.on_battery(&battery(1.0), false);
        assert!(c.go_no_go().is_ok());
        c.on_dock(&dock(ChargerState::ConstantCurrent));
        c.on_battery(&battery(0.5), false);
        assert!(
            c.go_no_go().is_err(),
            "no take-off while charging a low pack"
        );
        c.on_battery(&battery(1.0), false);
        assert_eq!(
            c.on_dock(&dock(ChargerState::Fault)),
            vec![ChargeNote::Fault(Fault::Charger)]
        );
        c.on_dock(&dock(ChargerState::Idle));
        assert!(
            c.go_no_go().is_err(),
            "a pack is unsafe after a charger fault"
        );
        c.on_dock(&dock(ChargerState::ConstantVoltage));
        assert_eq!(
            c.on_dock(&dock(ChargerState::Complete)),
            vec![ChargeNote::Complete { ah: 6.0 }]
        );
        assert!(c.go_no_go().is_ok());
        // Two sessions of 6 Ah each (the faulted one counts too): 12 / 7.5.
        assert!((c.cycles() - 1.6).abs() < 1e-12, "{}", c.cycles());
        let mut fused = dock(ChargerState::Idle);
        fused.thermal_fuse_open = true;
        c.on_dock(&fused);
        assert!(c.go_no_go().is_err());
    }

    /// PX4 SITL's pack, down on 50 %, read 75 % a moment after it
    /// disarmed, with no charger: no take-off on that. A charge then
    /// counts, and a pack that rests lower after a charge is taken as it
    /// reads.
    #[test]
    fn a_reading_that_rose_with_nothing_charging_is_not_flown_on() {
        let mut c = ChargeManager::new(PackSpec::default(), ChargeConfig::default(), true);
        c.on_battery(&battery(1.0), false);
        c.on_battery(&battery(0.5), true);
        c.on_landed();
        c.on_battery(&battery(0.75), false);
        let e = c.go_no_go().expect_err("a pack that only rested");
        assert!(e.contains("reads 75 %") && e.contains("read 50 %"), "{e}");
        // The dock's contacts closed but its charger idle: still no.
        c.on_dock(&dock(ChargerState::Idle));
        c.on_battery(&battery(0.8), false);
        assert!(c.go_no_go().is_err());
        // Charging: believed again, and cut short at the take-off level.
        c.on_dock(&dock(ChargerState::ConstantCurrent));
        c.on_battery(&battery(0.55), false);
        assert!(c.go_no_go().is_err(), "charging, below the level");
        c.on_battery(&battery(0.62), false);
        assert!(
            c.go_no_go().is_ok(),
            "a charge may be cut short at the level"
        );
        c.on_dock(&dock(ChargerState::Idle));
        c.on_battery(&battery(0.61), false);
        assert!(c.go_no_go().is_ok(), "{:?}", c.go_no_go());
        c.on_battery(&battery(0.59), false);
        assert!(
            c.go_no_go().is_err(),
            "below the level once it rested lower"
        );
        // The first take-off trusts the pack as it reads.
        let mut fresh = ChargeManager::new(PackSpec::default(), ChargeConfig::default(), true);
        fresh.on_battery(&battery(0.4), false);
        fresh.on_battery(&battery(0.9), false);
        assert!(fresh.go_no_go().is_ok());
    }

    #[test]
    fn the_reserve_is_the_path_home_plus_a_fixed_share() {
        let mut c = ChargeManager::new(PackSpec::default(), ChargeConfig::default(), true);
        c.on_battery(&battery(0.5), false);
        let left = c.energy_left_kj();
        assert!((left - 0.49 * 599.4).abs() < 1e-9);
        let reserve = c.reserve_kj();
        assert!(c.can_afford(10.0, left - reserve - 10.0));
        assert!(!c.can_afford(10.0, left - reserve - 9.0));
    }
}
