//! Wind and rain, hour by hour: a seeded AR(1) wind and a two-state rain
//! chain, or a table read from a CSV (`time_utc,wind_mps,rain_mm_h`).

use crate::rng::Rand;
use crate::scenario::WeatherModel;
use guard_core::mission::Weather;
use guard_core::time::{Date, Duration, Timestamp};

/// Where the weather comes from.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum WeatherSource {
    /// The seeded model.
    Seeded {
        /// Parameters.
        m: WeatherModel,
        /// Its stream.
        rng: Rand,
        /// Current wind, m/s.
        wind: f64,
        /// Raining now.
        raining: bool,
    },
    /// A table, sorted by time.
    Table(Vec<(Timestamp, Weather)>),
}

impl WeatherSource {
    /// The weather for the hour starting at `t`.
    pub fn next(&mut self, t: Timestamp) -> Weather {
        match self {
            WeatherSource::Seeded {
                m,
                rng,
                wind,
                raining,
            } => {
                let phi = m.wind_correlation;
                *wind = (m.wind_mean_mps
                    + phi * (*wind - m.wind_mean_mps)
                    + m.wind_sigma_mps * (1.0 - phi * phi).sqrt() * rng.normal())
                .max(0.0);
                *raining = if *raining {
                    !rng.chance(m.rain_stop_per_h)
                } else {
                    rng.chance(m.rain_start_per_h)
                };
                Weather {
                    wind_mps: *wind,
                    rain_mm_h: if *raining { m.rain_mm_h } else { 0.0 },
                }
            }
            WeatherSource::Table(rows) => {
                let k = rows.partition_point(|(rt, _)| *rt <= t);
                if k == 0 {
                    rows.first().map_or(calm(), |r| r.1)
                } else {
                    rows[k - 1].1
                }
            }
        }
    }
}

fn calm() -> Weather {
    Weather {
        wind_mps: 0.0,
        rain_mm_h: 0.0,
    }
}

/// Parse `YYYY-MM-DDTHH:MM` (optionally `:SS` and a trailing `Z`) as UTC.
pub fn parse_time(s: &str) -> Option<Timestamp> {
    let s = s.trim().trim_end_matches('Z');
    let (d, t) = s.split_once('T')?;
    let date: Date = d.parse().ok()?;
    let mut it = t.split(':');
    let h: i64 = it.next()?.parse().ok()?;
    let m: i64 = it.next()?.parse().ok()?;
    let sec: i64 = it.next().map_or(Some(0), |x| x.parse().ok())?;
    if it.next().is_some()
        || !(0..24).contains(&h)
        || !(0..60).contains(&m)
        || !(0..61).contains(&sec)
    {
        return None;
    }
    Some(Timestamp::from_date(date) + Duration::from_secs(h * 3600 + m * 60 + sec))
}

/// Read a weather CSV; errors name the line.
pub fn parse_csv(text: &str) -> Result<Vec<(Timestamp, Weather)>, String> {
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let n = k + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || (n == 1 && line.starts_with("time")) {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 3 {
            return Err(format!(
                "line {n}: expected 3 fields time_utc,wind_mps,rain_mm_h, found {}",
                f.len()
            ));
        }
        let t = parse_time(f[0])
            .ok_or_else(|| format!("line {n}: '{}' is not a time YYYY-MM-DDTHH:MM", f[0]))?;
        let num = |s: &str, what: &str| -> Result<f64, String> {
            match s.parse::<f64>() {
                Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
                _ => Err(format!("line {n}: {what} '{s}' is not a number >= 0")),
            }
        };
        let w = Weather {
            wind_mps: num(f[1], "wind_mps")?,
            rain_mm_h: num(f[2], "rain_mm_h")?,
        };
        if let Some((last, _)) = rows.last()
            && t <= *last
        {
            return Err(format!("line {n}: times must increase"));
        }
        rows.push((t, w));
    }
    if rows.is_empty() {
        return Err("no weather rows".into());
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_rows_and_errors() {
        let rows = parse_csv(
            "time_utc,wind_mps,rain_mm_h\n2025-07-01T00:00,3.0,0\n2025-07-01T01:00,12.5,1.5\n",
        )
        .expect("csv");
        assert_eq!(rows.len(), 2);
        let mut src = WeatherSource::Table(rows);
        let t = parse_time("2025-07-01T01:30").expect("time");
        assert_eq!(src.next(t).wind_mps, 12.5);
        assert!(
            parse_csv("2025-07-01T00:00,3.0\n")
                .expect_err("fields")
                .contains("line 1")
        );
        assert!(
            parse_csv("time_utc,wind_mps,rain_mm_h\n2025-07-01T00:00,abc,0\n")
                .expect_err("number")
                .contains("line 2")
        );
        assert!(parse_csv("2025-13-01T00:00,1,0\n").is_err());
    }
}
