//! The flight pack: series cells with their own capacity and state of
//! charge, an open-circuit-voltage curve, I^2R heating, Newton cooling and
//! the 75 C thermal fuse. Energy drawn is the vehicle model's; the pack
//! turns it into charge at the pack voltage.

use crate::rng::Rand;
use crate::scenario::BatteryModel;

/// LiPo open-circuit voltage by state of charge (assumed, typical curve).
const OCV: [(f64, f64); 12] = [
    (0.0, 3.27),
    (0.05, 3.61),
    (0.1, 3.69),
    (0.2, 3.73),
    (0.3, 3.77),
    (0.4, 3.79),
    (0.5, 3.82),
    (0.6, 3.87),
    (0.7, 3.92),
    (0.8, 3.98),
    (0.9, 4.06),
    (1.0, 4.20),
];

/// Open-circuit cell voltage at a state of charge (clamped to 0..1).
pub fn ocv(soc: f64) -> f64 {
    let s = soc.clamp(0.0, 1.0);
    for w in OCV.windows(2) {
        let ((s0, v0), (s1, v1)) = (w[0], w[1]);
        if s <= s1 {
            return v0 + (v1 - v0) * (s - s0) / (s1 - s0);
        }
    }
    OCV[OCV.len() - 1].1
}

/// One cell.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// State of charge, 0..1 (may fall below 0 when over-discharged).
    pub soc: f64,
}

/// The pack.
#[derive(Debug, Clone)]
pub struct Pack {
    m: BatteryModel,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Temperature, Celsius.
    pub temperature_c: f64,
    /// Whether the thermal fuse has opened.
    pub fuse_open: bool,
    /// Extra heat from a failing cell (an injected fault), W.
    pub extra_heat_w: f64,
    /// Current of the latest draw, A.
    pub current_a: f64,
}

impl Pack {
    /// A full pack with cell spread drawn from `rng`.
    pub fn new(m: &BatteryModel, rng: &mut Rand) -> Pack {
        let cells = (0..m.cells)
            .map(|_| Cell {
                capacity_ah: m.capacity_ah
                    * (1.0 + m.capacity_spread * rng.normal()).clamp(0.5, 1.5),
                soc: (1.0 - m.soc_spread * rng.uniform()).clamp(0.0, 1.0),
            })
            .collect();
        Pack {
            m: m.clone(),
            cells,
            temperature_c: m.ambient_c,
            fuse_open: false,
            extra_heat_w: 0.0,
            current_a: 0.0,
        }
    }

    /// The weakest cell's state of charge.
    pub fn soc_min(&self) -> f64 {
        self.cells
            .iter()
            .map(|c| c.soc)
            .fold(f64::INFINITY, f64::min)
    }

    /// Pack open-circuit voltage, V.
    pub fn voltage_v(&self) -> f64 {
        self.cells.iter().map(|c| ocv(c.soc)).sum()
    }

    /// Pack internal resistance, ohm.
    pub fn resistance_ohm(&self) -> f64 {
        f64::from(self.m.cells) * self.m.cell_resistance_mohm / 1000.0
    }

    /// Draw `kj` over `dt_s` seconds (flight).
    pub fn draw(&mut self, kj: f64, dt_s: f64) {
        if kj <= 0.0 {
            self.rest(dt_s.max(0.0));
            return;
        }
        let v = self.voltage_v().max(1.0);
        let ah = kj * 1000.0 / v / 3600.0;
        for c in &mut self.cells {
            c.soc -= ah / c.capacity_ah;
        }
        let i = if dt_s > 0.0 {
            kj * 1000.0 / dt_s / v
        } else {
            0.0
        };
        self.current_a = i;
        let heat_w = i * i * self.resistance_ohm();
        self.thermal(heat_w, dt_s);
    }

    /// No current for `dt_s` seconds: the pack only cools (or heats by a fault).
    pub fn rest(&mut self, dt_s: f64) {
        self.current_a = 0.0;
        self.thermal(0.0, dt_s);
    }

    /// Exact first-order thermal step with `heat_w` of internal heat.
    pub fn thermal(&mut self, heat_w: f64, dt_s: f64) {
        if dt_s <= 0.0 {
            return;
        }
        let k = self.m.cooling_w_per_k;
        let steady = self.m.ambient_c + (heat_w + self.extra_heat_w) / k;
        let decay = (-k * dt_s / self.m.heat_capacity_j_per_k).exp();
        let before = self.temperature_c;
        self.temperature_c = steady + (before - steady) * decay;
        if self.temperature_c >= self.m.fuse_c {
            self.fuse_open = true;
        }
    }

    /// Charge the cells: `current_a` into the pack, `bleed_a[i]` balanced
    /// off cell i, for `dt_s`.
    pub fn charge(&mut self, current_a: f64, bleed_a: &[f64], dt_s: f64) {
        for (k, c) in self.cells.iter_mut().enumerate() {
            let net = current_a - bleed_a.get(k).copied().unwrap_or(0.0);
            c.soc = (c.soc + net * dt_s / 3600.0 / c.capacity_ah).min(1.0);
        }
        self.current_a = -current_a;
        let heat_w = current_a * current_a * self.resistance_ohm();
        self.thermal(heat_w, dt_s);
    }

    /// The model.
    pub fn model(&self) -> &BatteryModel {
        &self.m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    #[test]
    fn a_lap_drains_and_warms_the_pack() {
        let m = BatteryModel::default();
        let mut p = Pack::new(&m, &mut Rand::new(1, Stream::Battery.id(0)));
        assert!(p.soc_min() > 0.99);
        // 150 kJ over 270 s (a lap of the paper's farm).
        p.draw(150.0, 270.0);
        let used = 1.0 - p.soc_min();
        assert!((0.2..0.3).contains(&used), "{used}");
        assert!(p.temperature_c > m.ambient_c + 1.0);
        assert!(!p.fuse_open);
        p.extra_heat_w = 80.0;
        p.rest(4.0 * 3600.0);
        assert!(p.fuse_open, "a failing cell at 80 W opens the 75 C fuse");
    }

    #[test]
    fn ocv_is_monotone() {
        let mut last = 0.0;
        for k in 0..=100 {
            let v = ocv(f64::from(k) / 100.0);
            assert!(v >= last);
            last = v;
        }
        assert_eq!(ocv(1.0), 4.2);
    }
}
