//! `guard replay FILE.mcap`: feeds a flight record's calls into the core
//! (a fresh mission per drone, from the record's own set-up) at full
//! speed, and checks that this build of the core gives out the same
//! commands and events. Where it does not, it names the first output that
//! differs and the call after which it came, and exits 1.

use anyhow::{Context, Result, bail};
use guard_adapters::record::read_record;
use guard_core::farm::geojson::parse_farm;
use guard_core::mission::policy::mlp::MlpPolicy;
use guard_core::mission::record::{replay, replay_with};
use std::path::Path;

/// Run `guard replay`.
pub fn run(path: &Path) -> Result<()> {
    let rec = read_record(path)?;
    let farm = parse_farm(&rec.setup.farm_geojson)
        .with_context(|| format!("the farm map in {}", path.display()))?;
    if rec.truncated {
        eprintln!(
            "{}: the record was cut short (a killed recorder): replaying what it holds",
            path.display()
        );
    }
    let started = std::time::Instant::now();
    let mut diverged = Vec::new();
    for (k, d) in rec.setup.drones.iter().enumerate() {
        let drone = k + 1;
        let records = rec.drones.get(&drone).map(Vec::as_slice).unwrap_or(&[]);
        let r = match &d.policy {
            None => replay(&farm, d.assignment.clone(), d.mission.clone(), records),
            Some(file) => {
                let p = MlpPolicy::new(file.clone())
                    .with_context(|| format!("drone {drone}: the learned policy in the record"))?;
                replay_with(&farm, d.assignment.clone(), d.mission.clone(), p, records)
            }
        }
        .with_context(|| format!("drone {drone}"))?;
        match &r.divergence {
            None => println!(
                "drone {drone}: {} calls replayed: the same {} commands and {} events{}",
                r.calls,
                r.commands,
                r.events,
                if r.untaken > 0 {
                    format!(" ({} more not yet taken when the record ended)", r.untaken)
                } else {
                    String::new()
                }
            ),
            Some(d) => {
                println!(
                    "drone {drone}: DIVERGED at {} #{} after call {} (t = {} us): recorded {}, replayed {}",
                    d.kind,
                    d.index,
                    d.after_call,
                    d.at.0,
                    d.recorded.as_deref().unwrap_or("nothing"),
                    d.replayed.as_deref().unwrap_or("nothing")
                );
                diverged.push(drone);
            }
        }
    }
    eprintln!(
        "replayed {} in {:.2} s",
        path.display(),
        started.elapsed().as_secs_f64()
    );
    if !diverged.is_empty() {
        bail!(
            "this build of the core decides differently from the record for drone(s) {diverged:?}"
        );
    }
    Ok(())
}
