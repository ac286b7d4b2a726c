//! Seeded sensor noise: the same seed gives the same numbers, so the same bytes on every link.
//!
//! `--noise datasheet` models the devices' stated errors:
//! - URG-04LX-UG01 ranges: ±30 mm below 1 m and ±3 % of the range beyond (thesis 3.1), taken as the
//!   3σ bound of a Gaussian error.
//! - GP9 position: 2.5 m CEP (gp9.md §5). CEP is the median radial error, 1.1774 σ for a circular
//!   Gaussian, so σ = 2.12 m per axis. GPS error wanders slowly rather than jumping, so each axis is
//!   a first-order Gauss–Markov process with a 120 s time constant.
//! - GP9 heading: ±1° dynamic (gp9.md §5), as a 3σ bound of white noise.
//! - Wheels: slip, a small random loss of each wheel's traction (modelled by the base emulator).

/// splitmix64: small, fast, and good enough for simulation noise.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Which noise model a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseModel {
    /// Perfect sensors: the thesis's simulation.
    #[default]
    None,
    /// The datasheets' errors (module docs).
    Datasheet,
}

impl NoiseModel {
    /// Parses `none` or `datasheet`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Self::None),
            "datasheet" => Some(Self::Datasheet),
            _ => None,
        }
    }

    /// The name `from_name` takes.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Datasheet => "datasheet",
        }
    }
}

/// The noise sources of one run, each with its own stream so that one device's traffic does not
/// change another's numbers.
#[derive(Debug, Clone)]
pub struct Noise {
    model: NoiseModel,
    range: Rng,
    gps: Rng,
    heading: Rng,
    gps_error: (f64, f64),
}

/// GP9 position error σ per axis, metres (2.5 m CEP / 1.1774).
pub const GPS_SIGMA_M: f64 = 2.5 / 1.1774;
/// Time constant of the GPS error's wander, seconds.
pub const GPS_TAU_S: f64 = 120.0;
/// GP9 heading error σ, radians (1° as 3σ).
pub const HEADING_SIGMA_RAD: f64 = 1.0 / 3.0 * std::f64::consts::PI / 180.0;

impl Noise {
    /// Noise for `model`, seeded with `seed`.
    pub fn new(model: NoiseModel, seed: u64) -> Self {
        let mut gps = Rng::new(seed.wrapping_mul(3).wrapping_add(1));
        let gps_error = match model {
            NoiseModel::None => (0.0, 0.0),
            NoiseModel::Datasheet => (gps.gaussian() * GPS_SIGMA_M, gps.gaussian() * GPS_SIGMA_M),
        };
        Self {
            model,
            range: Rng::new(seed.wrapping_mul(3)),
            gps,
            heading: Rng::new(seed.wrapping_mul(3).wrapping_add(2)),
            gps_error,
        }
    }

    /// The model.
    pub fn model(&self) -> NoiseModel {
        self.model
    }

    /// A measured range for a true range of `metres`, in metres.
    pub fn range(&mut self, metres: f64) -> f64 {
        match self.model {
            NoiseModel::None => metres,
            NoiseModel::Datasheet => {
                let bound = if metres < 1.0 { 0.030 } else { 0.03 * metres };
                let e = (self.range.gaussian() * bound / 3.0).clamp(-bound, bound);
                metres + e
            }
        }
    }

    /// Advances the GPS error by `dt_s` seconds and returns it (north, east), metres.
    pub fn gps_error(&mut self, dt_s: f64) -> (f64, f64) {
        if self.model == NoiseModel::None {
            return (0.0, 0.0);
        }
        let a = (-dt_s / GPS_TAU_S).exp();
        let s = GPS_SIGMA_M * (1.0 - a * a).sqrt();
        self.gps_error.0 = a * self.gps_error.0 + s * self.gps.gaussian();
        self.gps_error.1 = a * self.gps_error.1 + s * self.gps.gaussian();
        self.gps_error
    }

    /// A heading error, radians.
    pub fn heading_error(&mut self) -> f64 {
        match self.model {
            NoiseModel::None => 0.0,
            NoiseModel::Datasheet => (self.heading.gaussian() * HEADING_SIGMA_RAD)
                .clamp(-3.0 * HEADING_SIGMA_RAD, 3.0 * HEADING_SIGMA_RAD),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_and_none_is_exact() {
        let mut a = Noise::new(NoiseModel::Datasheet, 7);
        let mut b = Noise::new(NoiseModel::Datasheet, 7);
        for _ in 0..100 {
            assert_eq!(a.range(2.0).to_bits(), b.range(2.0).to_bits());
            assert_eq!(a.gps_error(0.05), b.gps_error(0.05));
        }
        let mut n = Noise::new(NoiseModel::None, 7);
        assert_eq!(n.range(2.0), 2.0);
        assert_eq!(n.gps_error(1.0), (0.0, 0.0));
    }

    #[test]
    fn datasheet_errors_have_the_stated_size() {
        let mut n = Noise::new(NoiseModel::Datasheet, 1);
        let k = 20000;
        let mut sum2 = 0.0;
        for _ in 0..k {
            let e = n.range(2.0) - 2.0;
            assert!(e.abs() <= 0.06 + 1e-12);
            sum2 += e * e;
        }
        let sigma = (sum2 / k as f64).sqrt();
        assert!((sigma - 0.02).abs() < 0.002, "{sigma}");
        // GPS error: the stationary spread matches the CEP-derived sigma.
        let mut radial = Vec::new();
        for seed in 0..400 {
            let mut g = Noise::new(NoiseModel::Datasheet, seed);
            let (n_, e_) = g.gps_error(1.0);
            radial.push((n_ * n_ + e_ * e_).sqrt());
        }
        radial.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let cep = radial[radial.len() / 2];
        assert!((cep - 2.5).abs() < 0.4, "CEP {cep}");
    }
}
