//! `guard plan`: one plan, written as JSON, QGroundControl `.plan`,
//! GeoJSON and SVG.

use crate::files::write_file;
use anyhow::Result;
use guard_core::farm::Farm;
use guard_core::plan::export::{plan_geojson, qgc_plan};
use guard_core::plan::{PlanConfig, plan};
use std::path::{Path, PathBuf};

/// Cruise speed written into `.plan` files, m/s (assumed).
pub const CRUISE_SPEED_MPS: f64 = 5.0;

/// Where to write.
pub struct Outputs {
    pub out: Option<PathBuf>,
    pub out_dir: Option<PathBuf>,
    pub qgc: Option<PathBuf>,
    pub geojson: Option<PathBuf>,
    pub svg: Option<PathBuf>,
}

fn numbered(path: &Path, drone: usize, drones: usize) -> PathBuf {
    if drones == 1 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "plan".into());
    path.with_file_name(format!("{stem}-drone{drone}.{ext}"))
}

/// Plans and writes.
pub fn run(farm: &Farm, cfg: &PlanConfig, mut o: Outputs) -> Result<()> {
    let started = std::time::Instant::now();
    let p = plan(farm, cfg).map_err(|e| anyhow::anyhow!("cannot plan '{}': {e}", farm.name))?;
    let elapsed = started.elapsed();
    if let Some(dir) = &o.out_dir {
        o.out.get_or_insert(dir.join("plan.json"));
        o.qgc.get_or_insert(dir.join("drone.plan"));
        o.geojson.get_or_insert(dir.join("plan.geojson"));
        o.svg.get_or_insert(dir.join("plan.svg"));
    }
    let json = serde_json::to_string_pretty(&p)? + "\n";
    match &o.out {
        Some(path) => write_file(path, &json)?,
        None => print!("{json}"),
    }
    if let Some(path) = &o.qgc {
        for d in &p.drones {
            let doc = qgc_plan(farm, &p, d, CRUISE_SPEED_MPS);
            write_file(
                &numbered(path, d.drone, p.drones.len()),
                &(serde_json::to_string_pretty(&doc)? + "\n"),
            )?;
        }
    }
    if let Some(path) = &o.geojson {
        write_file(
            path,
            &(serde_json::to_string_pretty(&plan_geojson(farm, &p))? + "\n"),
        )?;
    }
    if let Some(path) = &o.svg {
        write_file(path, &crate::svg::plan_svg(farm, &p))?;
    }
    eprintln!(
        "planned '{}' with {} for {} drone(s) in {:.1} ms: {:.2} kJ total, {} waypoints, {} dropped, {} of {} tours valid",
        farm.name,
        cfg.solver.name(),
        p.drones.len(),
        elapsed.as_secs_f64() * 1e3,
        p.total_energy_kj,
        p.coverage_waypoints_local_m.len(),
        p.dropped_waypoints.len(),
        p.drones.iter().filter(|d| d.valid).count(),
        p.drones.len()
    );
    for d in &p.drones {
        eprintln!(
            "  drone {} from {} at {} m: {:.1} m, {:.1} deg, {:.2} kJ{}",
            d.drone,
            d.station,
            d.altitude_m,
            d.distance_m,
            d.turn_deg,
            d.energy_kj,
            if d.valid {
                String::new()
            } else {
                format!(" INVALID: {}", d.problems.join("; "))
            }
        );
    }
    Ok(())
}
