//! WGS84 <-> local east-north frame (metres) around a farm origin.
//!
//! A local tangent-plane projection with the WGS84 ellipsoid's radii of
//! curvature at the origin: exact at the origin, centimetre-level over the
//! few kilometres of a farm, and exactly invertible. It must never be used
//! for areas larger than a few tens of kilometres (the farm reader refuses
//! them).

use glam::DVec2;
use serde::{Deserialize, Serialize};

const WGS84_A: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A geographic position in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatLon {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
}

/// The farm's local frame: x east, y north, metres from `origin`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalFrame {
    /// Where local (0, 0) is.
    pub origin: LatLon,
    m_per_deg_lat: f64,
    m_per_deg_lon: f64,
}

impl LocalFrame {
    /// A frame centred on `origin`.
    pub fn new(origin: LatLon) -> Self {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let phi = origin.lat_deg.to_radians();
        let s = phi.sin();
        let w = (1.0 - e2 * s * s).sqrt();
        let meridional = WGS84_A * (1.0 - e2) / (w * w * w);
        let prime_vertical = WGS84_A / w;
        Self {
            origin,
            m_per_deg_lat: meridional.to_radians(),
            m_per_deg_lon: (prime_vertical * phi.cos()).to_radians(),
        }
    }

    /// Geographic position to local metres.
    pub fn to_local(&self, p: LatLon) -> DVec2 {
        DVec2::new(
            (p.lon_deg - self.origin.lon_deg) * self.m_per_deg_lon,
            (p.lat_deg - self.origin.lat_deg) * self.m_per_deg_lat,
        )
    }

    /// Local metres to geographic position.
    pub fn to_wgs84(&self, p: DVec2) -> LatLon {
        LatLon {
            lat_deg: self.origin.lat_deg + p.y / self.m_per_deg_lat,
            lon_deg: self.origin.lon_deg + p.x / self.m_per_deg_lon,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_scale() {
        let f = LocalFrame::new(LatLon {
            lat_deg: 44.854,
            lon_deg: -92.818,
        });
        let p = DVec2::new(245.0, 190.0);
        let back = f.to_local(f.to_wgs84(p));
        assert!((back - p).length() < 1e-9);
        // WGS84 radii of curvature at 44.854 N, computed independently.
        assert!((f.m_per_deg_lat - 111_128.92).abs() < 0.01);
        assert!((f.m_per_deg_lon - 79_046.82).abs() < 0.01);
    }
}
