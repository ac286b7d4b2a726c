//! Latitude and longitude of the simulated world's points, for the emulated GP9.
//!
//! The world is the local tangent plane at the GP9's home: x east, y north, metres. A point's
//! latitude and longitude follow from the WGS-84 ellipsoid's radii of curvature at the home's
//! latitude (meridian radius M for north, parallel radius N cos φ for east), which over a world's
//! few hundred metres is the plane to well under a millimetre. Written from the WGS-84 definition
//! (`docs/devices.md`, "GP9: latitude and longitude"), not from the firmware's conversion, so the
//! two can be held against each other.

use rota_firmware::drivers::gp9::GeoPoint;

/// WGS-84 semi-major axis (equatorial radius), metres: a defining constant.
pub const WGS84_SEMI_MAJOR_M: f64 = 6_378_137.0;
/// WGS-84 inverse flattening (dimensionless): a defining constant.
pub const WGS84_INVERSE_FLATTENING: f64 = 298.257_223_563;

/// First eccentricity squared of the ellipsoid, e² = f (2 − f) (dimensionless).
fn eccentricity_squared() -> f64 {
    let f = 1.0 / WGS84_INVERSE_FLATTENING;
    f * (2.0 - f)
}

/// Metres per radian northwards and eastwards at latitude `lat_deg` (degrees): the meridian
/// radius M = a (1 − e²) / (1 − e² sin²φ)^(3/2) and the parallel radius N cos φ with
/// N = a / √(1 − e² sin²φ).
pub fn metres_per_radian(lat_deg: f64) -> (f64, f64) {
    let e2 = eccentricity_squared();
    let (sin, cos) = lat_deg.to_radians().sin_cos();
    let k = 1.0 - e2 * sin * sin;
    let prime_vertical = WGS84_SEMI_MAJOR_M / k.sqrt();
    let meridian = prime_vertical * (1.0 - e2) / k;
    (meridian, prime_vertical * cos)
}

/// A longitude difference brought into [−180, 180) degrees: a world near the antimeridian spans
/// it the short way.
fn short_way_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Latitude/longitude of the point `north_m`, `east_m` metres from `home`.
pub fn latlon_at(home: GeoPoint, north_m: f64, east_m: f64) -> GeoPoint {
    let (m, n) = metres_per_radian(home.lat_deg);
    // At a pole there is no east; the longitude stays.
    let dlon_deg = if n.abs() > 1e-9 {
        (east_m / n).to_degrees()
    } else {
        0.0
    };
    GeoPoint {
        lat_deg: home.lat_deg + (north_m / m).to_degrees(),
        lon_deg: short_way_deg(home.lon_deg + dlon_deg),
    }
}

/// Metres (north, east) of `p` from `home`: the inverse of [`latlon_at`].
pub fn north_east_of(home: GeoPoint, p: GeoPoint) -> (f64, f64) {
    let (m, n) = metres_per_radian(home.lat_deg);
    (
        (p.lat_deg - home.lat_deg).to_radians() * m,
        short_way_deg(p.lon_deg - home.lon_deg).to_radians() * n,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_degree_at_45_degrees_is_the_published_length() {
        // The usual series for WGS-84: a degree of latitude at 45° is 111 131.75 m, one of
        // longitude 78 846.8 m.
        let (m, n) = metres_per_radian(45.0);
        let degree = 1f64.to_radians();
        assert!((m * degree - 111_131.75).abs() < 0.5, "{}", m * degree);
        assert!((n * degree - 78_846.8).abs() < 0.5, "{}", n * degree);
        // At the equator a degree of longitude is the equator's circumference over 360.
        let (_, n0) = metres_per_radian(0.0);
        assert!((n0 - WGS84_SEMI_MAJOR_M).abs() < 1e-6);
    }

    #[test]
    fn round_trips_and_crosses_the_antimeridian_the_short_way() {
        let home = GeoPoint {
            lat_deg: -12.5,
            lon_deg: 179.9995,
        };
        for &(nm, em) in &[(0.0, 0.0), (250.0, -80.0), (-40.0, 300.0)] {
            let p = latlon_at(home, nm, em);
            assert!(p.lon_deg >= -180.0 && p.lon_deg < 180.0, "{p:?}");
            let (n, e) = north_east_of(home, p);
            assert!((n - nm).abs() < 1e-6 && (e - em).abs() < 1e-6, "{n} {e}");
        }
        // 100 m east of the home is across the antimeridian.
        assert!(latlon_at(home, 0.0, 100.0).lon_deg < 0.0);
    }
}
