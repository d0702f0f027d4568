//! Small SVG writer for GUARD's pictures: farm maps with tours, bar charts.
//!
//! Hand-written SVG keeps the build lean (no plotting crate, no fonts
//! needed); it only formats, it never reads or decides anything.

use glam::DVec2;
use guard_core::farm::{Farm, Footprint, ObstacleKind};
use guard_core::plan::Plan;
use std::fmt::Write;

/// Colours of drone tours, in order.
pub const TOUR_COLOURS: [&str; 6] = [
    "#d62728", "#1f77b4", "#9467bd", "#ff7f0e", "#17becf", "#8c564b",
];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

struct View {
    lo: DVec2,
    scale: f64,
    height: f64,
    margin: f64,
}

impl View {
    fn p(&self, p: DVec2) -> (f64, f64) {
        (
            self.margin + (p.x - self.lo.x) * self.scale,
            self.margin + self.height - (p.y - self.lo.y) * self.scale,
        )
    }
    fn points(&self, pts: &[DVec2]) -> String {
        pts.iter()
            .map(|q| {
                let (x, y) = self.p(*q);
                format!("{x:.2},{y:.2}")
            })
            .collect::<Vec<_>>()
            .join(" ")
    }
}

fn footprint(out: &mut String, v: &View, fp: &Footprint, style: &str) {
    match fp {
        Footprint::Polygon(r) => {
            let _ = writeln!(out, r#"<polygon points="{}" {style}/>"#, v.points(r));
        }
        Footprint::Circle { center, radius_m } => {
            let (x, y) = v.p(*center);
            let _ = writeln!(
                out,
                r#"<circle cx="{x:.2}" cy="{y:.2}" r="{:.2}" {style}/>"#,
                radius_m * v.scale
            );
        }
    }
}

fn view_for(farm: &Farm, width: f64) -> View {
    let (lo, hi) = farm.boundary.bounds();
    let ext = hi - lo;
    let scale = (width - 80.0) / ext.x.max(1.0);
    View {
        lo,
        scale,
        height: ext.y * scale,
        margin: 40.0,
    }
}

/// The field, its zones and obstacles.
fn farm_layer(s: &mut String, v: &View, farm: &Farm) {
    let mut outer = String::new();
    let _ = write!(outer, "M {} Z", v.points(&farm.boundary.outer));
    for h in &farm.boundary.holes {
        let _ = write!(outer, " M {} Z", v.points(h));
    }
    let _ = writeln!(
        s,
        r##"<path d="{outer}" fill="#eef6e4" fill-rule="evenodd" stroke="#e67e22" stroke-width="2.5"/>"##
    );
    for z in &farm.non_observable {
        footprint(
            s,
            v,
            &z.footprint,
            r##"fill="#bbbbbb" fill-opacity="0.35" stroke="#888" stroke-dasharray="4 3""##,
        );
    }
    for z in &farm.no_fly {
        footprint(
            s,
            v,
            &z.footprint,
            r##"fill="#7fb3e6" fill-opacity="0.6" stroke="#2c6fb2""##,
        );
    }
    for o in &farm.obstacles {
        let fill = match o.kind {
            ObstacleKind::Tree => "#3c8d3c",
            ObstacleKind::Building => "#4a6fa5",
            ObstacleKind::Other => "#7f7f7f",
        };
        footprint(
            s,
            v,
            &o.footprint,
            &format!(r##"fill="{fill}" fill-opacity="0.75" stroke="#222" stroke-width="0.8""##),
        );
    }
}

/// The docks, as stars with their ids.
fn stations_layer(s: &mut String, v: &View, farm: &Farm) {
    for st in &farm.stations {
        let (x, y) = v.p(st.position);
        let star: String = (0..10)
            .map(|k| {
                let r = if k % 2 == 0 { 9.0 } else { 4.0 };
                let a = std::f64::consts::PI * (k as f64 / 5.0) - std::f64::consts::FRAC_PI_2;
                format!("{:.2},{:.2}", x + r * a.cos(), y + r * a.sin())
            })
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            r##"<polygon points="{star}" fill="#f39c12" stroke="#7e5109"/>"##
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.2}" y="{:.2}">{}</text>"#,
            x + 10.0,
            y - 6.0,
            esc(&st.id.0)
        );
    }
}

/// The farm, its obstacles and zones, the waypoints (dropped ones crossed)
/// and every drone's tour, with a legend of the figures.
pub fn plan_svg(farm: &Farm, plan: &Plan) -> String {
    let width = 900.0;
    let v = view_for(farm, width);
    let height = v.height;
    let legend_h = 30.0 + 18.0 * plan.drones.len() as f64;
    let total_h = height + 80.0 + legend_h;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{total_h:.0}" viewBox="0 0 {width:.0} {total_h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="40" y="24" font-size="15">{} — solver {}, seed {}</text>"#,
        esc(&plan.farm),
        plan.solver.name(),
        plan.seed
    );
    farm_layer(&mut s, &v, farm);
    for (k, d) in plan.drones.iter().enumerate() {
        let colour = TOUR_COLOURS[k % TOUR_COLOURS.len()];
        let pts: Vec<DVec2> = d
            .path_local_m
            .iter()
            .map(|p| DVec2::new(p[0], p[1]))
            .collect();
        let dash = if k % 2 == 1 {
            r#" stroke-dasharray="7 4""#
        } else {
            ""
        };
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2" stroke-linejoin="round"{dash}/>"#,
            v.points(&pts)
        );
        // Direction arrows at segment midpoints.
        for w in pts.windows(2) {
            let (a, b) = (v.p(w[0]), v.p(w[1]));
            let (mx, my) = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
            let ang = (b.1 - a.1).atan2(b.0 - a.0).to_degrees();
            let _ = writeln!(
                s,
                r#"<path d="M -5 -3.5 L 3 0 L -5 3.5 Z" fill="{colour}" transform="translate({mx:.2} {my:.2}) rotate({ang:.1})"/>"#
            );
        }
    }
    for w in &plan.coverage_waypoints_local_m {
        let (x, y) = v.p(DVec2::new(w[0], w[1]));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.2}" cy="{y:.2}" r="3.2" fill="#222"/>"##
        );
    }
    for d in &plan.dropped_waypoints {
        let (x, y) = v.p(DVec2::new(d.local_m[0], d.local_m[1]));
        let _ = writeln!(
            s,
            r##"<path d="M {} {} l 8 8 m 0 -8 l -8 8" stroke="#c0392b" stroke-width="2"/>"##,
            x - 4.0,
            y - 4.0
        );
    }
    stations_layer(&mut s, &v, farm);
    let mut y = height + 70.0;
    let _ = writeln!(
        s,
        r#"<text x="40" y="{y:.0}">total {:.2} kJ · {} waypoints, {} dropped (crossed) · {} path crossing(s) between drones</text>"#,
        plan.total_energy_kj,
        plan.coverage_waypoints_local_m.len(),
        plan.dropped_waypoints.len(),
        plan.path_crossings
    );
    for (k, d) in plan.drones.iter().enumerate() {
        y += 18.0;
        let colour = TOUR_COLOURS[k % TOUR_COLOURS.len()];
        let _ = writeln!(
            s,
            r#"<rect x="40" y="{:.0}" width="14" height="4" fill="{colour}"/><text x="60" y="{y:.0}">drone {} from {} at {:.0} m: {:.1} m, {:.0} deg, {:.2} kJ{}</text>"#,
            y - 5.0,
            d.drone,
            esc(&d.station.0),
            d.altitude_m,
            d.distance_m,
            d.turn_deg,
            d.energy_kj,
            if d.valid { "" } else { " (INVALID)" }
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The opening of a chart: the svg element, a white page and the title.
fn chart_open(width: f64, height: f64, left: f64, title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="24" font-size="15">{}</text>"#,
        esc(title)
    );
    s
}

/// A grouped bar chart: one group per label, one bar per series, with
/// value labels.
pub fn bar_chart(
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[(String, Vec<Option<f64>>)],
) -> String {
    let width = 900.0;
    let height = 420.0;
    let (left, right, top, bottom) = (70.0, 20.0, 40.0, 90.0);
    let max = series
        .iter()
        .flat_map(|(_, v)| v.iter().flatten())
        .fold(0.0f64, |a, b| a.max(*b))
        .max(1e-9);
    let plot_w = width - left - right;
    let plot_h = height - top - bottom;
    let mut s = chart_open(width, height, left, title);
    let step = max / 5.0;
    for k in 0..=5 {
        let val = max * k as f64 / 5.0;
        let y = top + plot_h - plot_h * k as f64 / 5.0;
        let _ = writeln!(
            s,
            r##"<line x1="{left}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            width - right,
            left - 6.0,
            y + 4.0,
            tick_label(val, step)
        );
    }
    let _ = writeln!(
        s,
        r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
        top + plot_h / 2.0,
        esc(y_label)
    );
    let gw = plot_w / groups.len().max(1) as f64;
    let bw = gw * 0.8 / series.len().max(1) as f64;
    for (g, label) in groups.iter().enumerate() {
        let gx = left + g as f64 * gw + gw * 0.1;
        for (k, (_, vals)) in series.iter().enumerate() {
            if let Some(Some(val)) = vals.get(g) {
                let h = plot_h * val / max;
                let x = gx + k as f64 * bw;
                let colour = TOUR_COLOURS[k % TOUR_COLOURS.len()];
                let _ = writeln!(
                    s,
                    r#"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{h:.1}" fill="{colour}"/>"#,
                    top + plot_h - h,
                    bw * 0.92
                );
                let _ = writeln!(
                    s,
                    r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="10">{val:.1}</text>"#,
                    x + bw * 0.46,
                    top + plot_h - h - 3.0
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            gx + gw * 0.4,
            top + plot_h + 18.0,
            esc(label)
        );
    }
    for (k, (name, _)) in series.iter().enumerate() {
        let x = left + k as f64 * 160.0;
        let y = height - 30.0;
        let colour = TOUR_COLOURS[k % TOUR_COLOURS.len()];
        let _ = writeln!(
            s,
            r#"<rect x="{x:.1}" y="{:.1}" width="12" height="12" fill="{colour}"/><text x="{:.1}" y="{y:.1}">{}</text>"#,
            y - 10.0,
            x + 16.0,
            esc(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// One line of a line chart: name and (x, y) points.
pub type Series = (String, Vec<(f64, f64)>);

/// A y-axis tick value with as many decimals as ticks `step` apart need
/// to differ (0.2 apart: one; 20 apart: none).
fn tick_label(val: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step < 1.0 {
        ((-step.log10()).ceil() as usize).min(4)
    } else {
        0
    };
    format!("{val:.decimals$}")
}

/// A line chart with labelled x ticks; x spans the data and the ticks (a
/// recall axis ticked 0 to 1 reaches 1 where the curve stops short of it),
/// y comes from `y_range` or the data.
pub fn line_chart(
    title: &str,
    y_label: &str,
    x_ticks: &[(f64, String)],
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> String {
    let (width, height) = (900.0, 380.0);
    let (left, right, top, bottom) = (70.0, 20.0, 40.0, 70.0);
    let xs = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.0))
        .chain(x_ticks.iter().map(|t| t.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (x0, x1) = if x0.is_finite() && x1 > x0 {
        (x0, x1)
    } else {
        (0.0, 1.0)
    };
    let (y0, y1) = y_range.unwrap_or_else(|| {
        let m = series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .fold(0.0f64, f64::max);
        (0.0, if m > 0.0 { m * 1.05 } else { 1.0 })
    });
    let pw = width - left - right;
    let ph = height - top - bottom;
    let px = |x: f64| left + (x - x0) / (x1 - x0) * pw;
    let py = |y: f64| top + ph - (y - y0) / (y1 - y0).max(1e-12) * ph;
    let mut s = chart_open(width, height, left, title);
    let step = (y1 - y0) / 5.0;
    for k in 0..=5 {
        let val = y0 + (y1 - y0) * k as f64 / 5.0;
        let y = py(val);
        let _ = writeln!(
            s,
            r##"<line x1="{left}" x2="{:.1}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            width - right,
            left - 6.0,
            y + 4.0,
            tick_label(val, step)
        );
    }
    for (x, label) in x_ticks {
        let xx = px(*x);
        let _ = writeln!(
            s,
            r##"<line x1="{xx:.1}" x2="{xx:.1}" y1="{top}" y2="{:.1}" stroke="#eee"/><text x="{xx:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            top + ph,
            top + ph + 16.0,
            esc(label)
        );
    }
    let _ = writeln!(
        s,
        r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
        top + ph / 2.0,
        esc(y_label)
    );
    for (k, (name, pts)) in series.iter().enumerate() {
        let colour = TOUR_COLOURS[k % TOUR_COLOURS.len()];
        let path: Vec<String> = pts
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.6"/>"#,
            path.join(" ")
        );
        let ly = height - 22.0;
        let lx = left + k as f64 * 260.0;
        let _ = writeln!(
            s,
            r#"<rect x="{lx:.0}" y="{:.0}" width="14" height="4" fill="{colour}"/><text x="{:.0}" y="{ly:.0}">{}</text>"#,
            ly - 5.0,
            lx + 20.0,
            esc(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The farm with a season's deer incursions (entry to grazing spot; red
/// when scared off, grey when not) and one night's flown track.
pub fn season_map(
    farm: &Farm,
    title: &str,
    incursions: &[([f64; 2], [f64; 2], bool)],
    track: &[(usize, [f64; 2], [f64; 2])],
) -> String {
    let width = 900.0;
    let v = view_for(farm, width);
    let total_h = v.height + 110.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{total_h:.0}" viewBox="0 0 {width:.0} {total_h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="40" y="24" font-size="15">{}</text>"#,
        esc(title)
    );
    farm_layer(&mut s, &v, farm);
    for (d, a, b) in track {
        let colour = TOUR_COLOURS[(d.saturating_sub(1) + 1) % TOUR_COLOURS.len()];
        let (p, q) = (v.p(DVec2::new(a[0], a[1])), v.p(DVec2::new(b[0], b[1])));
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-opacity="0.8" stroke-width="1.6"/>"#,
            p.0, p.1, q.0, q.1
        );
    }
    for (entry, spot, deterred) in incursions {
        let (p, q) = (
            v.p(DVec2::new(entry[0], entry[1])),
            v.p(DVec2::new(spot[0], spot[1])),
        );
        let colour = if *deterred { "#c0392b" } else { "#555555" };
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-opacity="0.25"/><circle cx="{:.1}" cy="{:.1}" r="2.2" fill="{colour}" fill-opacity="0.6"/>"#,
            p.0, p.1, q.0, q.1, q.0, q.1
        );
    }
    stations_layer(&mut s, &v, farm);
    let y = v.height + 75.0;
    let _ = writeln!(
        s,
        r##"<circle cx="46" cy="{:.0}" r="3" fill="#c0392b"/><text x="56" y="{y:.0}">incursion scared off (entry to grazing spot)</text><circle cx="346" cy="{:.0}" r="3" fill="#555555"/><text x="356" y="{y:.0}">incursion not scared off</text><rect x="600" y="{:.0}" width="14" height="4" fill="{}"/><text x="620" y="{y:.0}">drone track of the traced night</text>"##,
        y - 4.0,
        y - 4.0,
        y - 5.0,
        TOUR_COLOURS[1]
    );
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn y_ticks_between_zero_and_one_keep_their_decimals() {
        let series: Vec<Series> = vec![("deer".into(), vec![(0.0, 1.0), (1.0, 0.0)])];
        let svg = line_chart("pr", "precision", &[], &series, Some((0.0, 1.0)));
        for tick in ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"] {
            assert!(svg.contains(&format!(">{tick}</text>")), "no tick {tick}");
        }
        assert_eq!(tick_label(40.0, 20.0), "40");
        assert_eq!(tick_label(0.15, 0.05), "0.15");
    }

    #[test]
    fn x_ticks_past_the_data_stay_inside_the_plot() {
        // A precision-recall curve whose recall stops at 0.95, ticked 0 to 1.
        let series: Vec<Series> = vec![("deer".into(), vec![(0.01, 1.0), (0.95, 0.1)])];
        let ticks: Vec<(f64, String)> = (0..=10)
            .map(|k| (k as f64 / 10.0, format!("{:.1}", k as f64 / 10.0)))
            .collect();
        let svg = line_chart("pr", "precision", &ticks, &series, Some((0.0, 1.0)));
        let xs: Vec<f64> = svg
            .lines()
            .filter(|l| l.contains("stroke=\"#eee\""))
            .filter_map(|l| l.split("x1=\"").nth(1)?.split('"').next()?.parse().ok())
            .collect();
        assert_eq!(xs.len(), 11);
        assert_eq!(xs[0], 70.0, "0 sits on the left edge");
        assert_eq!(xs[10], 880.0, "1 sits on the right edge");
        // The curve's last point, recall 0.95, is 95 % of the way across.
        assert!(svg.contains("839.5,"), "{svg}");
    }
}
