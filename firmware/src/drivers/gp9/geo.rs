//! Latitude/longitude ↔ local north/east metres about a home point (docs/interfaces.md: GP9 frame).

/// WGS-84 semi-major axis, metres.
const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A WGS-84 position, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeoPoint {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
}

/// Metres per radian of latitude (meridian radius) and of longitude (parallel radius) at `lat_deg`.
fn radii(lat_deg: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let phi = lat_deg.to_radians();
    let s = libm::sin(phi);
    let w = libm::sqrt(1.0 - e2 * s * s);
    let meridian = WGS84_A * (1.0 - e2) / (w * w * w);
    let prime_vertical = WGS84_A / w;
    (meridian, prime_vertical * libm::cos(phi))
}

/// Longitude difference wrapped to [-180, 180) degrees, so homes near the antimeridian work.
fn wrap_deg(d: f64) -> f64 {
    let r = libm::fmod(d + 180.0, 360.0);
    (if r < 0.0 { r + 360.0 } else { r }) - 180.0
}

/// Local tangent-plane conversion about `home` (WGS-84 radii at the home latitude; fine for a
/// few km). Returns (north, east) metres of `p` from `home`.
pub fn latlon_to_north_east(home: GeoPoint, p: GeoPoint) -> (f64, f64) {
    let (m, n) = radii(home.lat_deg);
    let north = (p.lat_deg - home.lat_deg).to_radians() * m;
    let east = wrap_deg(p.lon_deg - home.lon_deg).to_radians() * n;
    (north, east)
}

/// The inverse of [`latlon_to_north_east`]: the point `north_m`, `east_m` metres from `home`.
pub fn north_east_to_latlon(home: GeoPoint, north_m: f64, east_m: f64) -> GeoPoint {
    let (m, n) = radii(home.lat_deg);
    let dlon = if n.abs() > 1e-9 {
        (east_m / n).to_degrees()
    } else {
        0.0
    };
    GeoPoint {
        lat_deg: home.lat_deg + (north_m / m).to_degrees(),
        lon_deg: wrap_deg(home.lon_deg + dlon),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ISEL: GeoPoint = GeoPoint {
        lat_deg: 38.7567,
        lon_deg: -9.1164,
    };

    #[test]
    fn one_arc_minute_of_latitude_is_about_a_nautical_mile() {
        let p = GeoPoint {
            lat_deg: ISEL.lat_deg + 1.0 / 60.0,
            lon_deg: ISEL.lon_deg,
        };
        let (n, e) = latlon_to_north_east(ISEL, p);
        // 1852 m is the mean; at 38.8° the meridian minute is about 1850 m.
        assert!((n - 1850.0).abs() < 5.0, "{n}");
        assert!(e.abs() < 1e-9);
    }

    #[test]
    fn longitude_shrinks_with_cos_latitude_and_round_trips() {
        let (n, e) = latlon_to_north_east(
            ISEL,
            GeoPoint {
                lat_deg: ISEL.lat_deg,
                lon_deg: ISEL.lon_deg + 0.01,
            },
        );
        assert!(n.abs() < 1e-9);
        assert!((e - 868.0).abs() < 3.0, "{e}");
        for &(nm, em) in &[(0.0, 0.0), (123.4, -56.7), (-2000.0, 3000.0)] {
            let p = north_east_to_latlon(ISEL, nm, em);
            let (n2, e2) = latlon_to_north_east(ISEL, p);
            assert!((n2 - nm).abs() < 1e-6 && (e2 - em).abs() < 1e-6);
        }
    }

    #[test]
    fn antimeridian_is_crossed_the_short_way() {
        let home = GeoPoint {
            lat_deg: 0.0,
            lon_deg: 179.9999,
        };
        let p = GeoPoint {
            lat_deg: 0.0,
            lon_deg: -179.9999,
        };
        let (_, e) = latlon_to_north_east(home, p);
        assert!((e - 22.26).abs() < 0.1, "{e}");
        let back = north_east_to_latlon(home, 0.0, e);
        assert!((back.lon_deg - p.lon_deg).abs() < 1e-9, "{back:?}");
    }
}
