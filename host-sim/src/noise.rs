//! Seeded sensor noise: the same seed gives the same numbers, so the same bytes on every link.
//!
//! `--noise datasheet` models the devices' stated errors:
//! - URG-04LX-UG01 ranges: ±30 mm below 1 m and ±3 % of the range beyond (thesis 3.1), taken as the
//!   3σ bound of a Gaussian error.
//! - GP9 position: 2.5 m CEP (docs/gp9.md §5). CEP is the median radial error, 1.1774 σ for a circular
//!   Gaussian, so σ = 2.12 m per axis. GPS error wanders slowly rather than jumping, so each axis is
//!   a first-order Gauss–Markov process with a 120 s time constant.
//! - GP9 heading: ±1° dynamic (docs/gp9.md §5), as a 3σ bound of white noise.
//! - Wheels: slip, a small random loss of each wheel's traction (modelled by the base emulator):
//!   grip uniform in [1 − 0.02, 1] per wheel per step.
//!
//! `--noise harsh` is a deliberately bad day, beyond the datasheets:
//! - Wheels: 5 % slip (grip uniform in [0.95, 1] per wheel per step), and the front-left wheel's
//!   grip a constant 3 % lower still ([`HARSH_GRIP_BIAS`]), so odometry drifts sideways and turns.
//! - URG: the datasheet range error, plus outliers on 1 % of steps each: a spurious short return
//!   (uniform between 0.05 m and the true range, or the 5.6 m limit where there is no return), and
//!   a dropped step (error code 0, "no object", which the firmware takes as seen-free: what a
//!   black or glancing surface gives). And occasional bursts: on 0.01 % of steps a run of 5–40
//!   consecutive steps starts that all read error code 7 ([`HARSH_RUN_CODE`]; about 7 % of scans
//!   have one).
//! - GP9 heading: a constant +3° bias plus the datasheet's white noise (±1°, 3σ).
//! - GP9 position: 5 m CEP (σ = 5 / 1.1774 = 4.25 m per axis), Gauss–Markov wander with the
//!   datasheet's 120 s time constant.
//!
//! Every source draws from its own stream (range, GPS, heading, URG outliers; wheel slip in the
//! base emulator), so one device's traffic does not change another's numbers, and the same seed
//! gives the same numbers. The datasheet model's streams are unchanged by the harsh model's
//! existence (its outlier stream is never drawn).

pub use crate::rng::Rng;

/// Which noise model a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseModel {
    /// Perfect sensors: the thesis's simulation.
    #[default]
    None,
    /// The datasheets' errors (module docs).
    Datasheet,
    /// Worse than the datasheets: more slip with a biased wheel, URG outliers and dropouts, a
    /// heading bias, a 5 m CEP GPS (module docs).
    Harsh,
}

impl NoiseModel {
    /// Parses `none`, `datasheet` or `harsh`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Self::None),
            "datasheet" => Some(Self::Datasheet),
            "harsh" => Some(Self::Harsh),
            _ => None,
        }
    }

    /// The name `from_name` takes.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Datasheet => "datasheet",
            Self::Harsh => "harsh",
        }
    }

    /// The GP9 position error's σ per axis, metres (CEP / 1.1774); 0 for a perfect GPS.
    pub fn gps_sigma_m(self) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Datasheet => GPS_SIGMA_M,
            Self::Harsh => HARSH_GPS_SIGMA_M,
        }
    }

    /// The GP9 position's circular error probable, metres.
    pub fn gps_cep_m(self) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Datasheet => GPS_CEP_M,
            Self::Harsh => HARSH_GPS_CEP_M,
        }
    }

    /// Largest random fraction of a wheel's rim speed lost to the ground per step (slip);
    /// the base emulator's `SimBaseConfig::slip`.
    pub fn wheel_slip(self) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Datasheet => 0.02,
            Self::Harsh => 0.05,
        }
    }

    /// The wheels' mean grip: the fraction of their rim speed they cover on the ground on
    /// average, over the random slip and the four wheels' constant losses (1 without noise,
    /// 0.99 under datasheet noise, 0.9675 under harsh). What a robot with these wheels measures
    /// when it calibrates its odometry by driving a known distance.
    pub fn mean_wheel_grip(self) -> f64 {
        1.0 - self.wheel_slip() / 2.0 - self.wheel_grip_bias().iter().sum::<f64>() / 4.0
    }

    /// Constant grip loss per wheel (FL, FR, BL, BR), fractions of rim speed, on top of the
    /// random slip; the base emulator's `SimBaseConfig::grip_bias`.
    pub fn wheel_grip_bias(self) -> [f64; 4] {
        match self {
            Self::None | Self::Datasheet => [0.0; 4],
            Self::Harsh => [HARSH_GRIP_BIAS, 0.0, 0.0, 0.0],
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
    outlier: Rng,
    gps_error: (f64, f64),
    /// Steps left in the current URG error-code run.
    run_left: u32,
}

/// What one URG step reads under [`Noise::urg_step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UrgStep {
    /// A range, metres (the true one with the range error, or a spurious short return).
    Range(f64),
    /// No return within range (error code 0).
    NoReturn,
    /// A URG error code (1..=19) instead of a range.
    Code(u16),
}

/// GP9 position CEP under datasheet noise, metres (docs/gp9.md §5).
pub const GPS_CEP_M: f64 = 2.5;
/// GP9 position error σ per axis, metres (2.5 m CEP / 1.1774).
pub const GPS_SIGMA_M: f64 = 2.5 / 1.1774;
/// GP9 position CEP under harsh noise, metres.
pub const HARSH_GPS_CEP_M: f64 = 5.0;
/// GP9 position error σ per axis under harsh noise, metres (5 m CEP / 1.1774).
pub const HARSH_GPS_SIGMA_M: f64 = 5.0 / 1.1774;
/// Constant heading bias under harsh noise, radians (+3°).
pub const HARSH_HEADING_BIAS_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// Constant extra grip loss of the front-left wheel under harsh noise, fraction of rim speed.
pub const HARSH_GRIP_BIAS: f64 = 0.03;
/// Share of URG steps with a spurious short return under harsh noise.
pub const HARSH_SHORT_RETURN_P: f64 = 0.01;
/// Share of URG steps dropped (error code 0) under harsh noise.
pub const HARSH_DROP_P: f64 = 0.01;
/// Chance per URG step that an error-code run starts under harsh noise.
pub const HARSH_RUN_START_P: f64 = 0.0001;
/// Shortest and longest error-code run, steps.
pub const HARSH_RUN_STEPS: (u32, u32) = (5, 40);
/// The error code of a run's steps (URG code 7: neighbouring steps in error).
pub const HARSH_RUN_CODE: u16 = 7;
/// Shortest spurious return, metres.
pub const HARSH_SHORT_MIN_M: f64 = 0.05;
/// The URG's range limit (PP DMAX), metres: spurious returns where there is no return lie below it.
const URG_LIMIT_M: f64 = crate::truth::urg::MAX_RANGE_M;
/// Time constant of the GPS error's wander, seconds.
pub const GPS_TAU_S: f64 = 120.0;
/// GP9 heading error σ, radians (1° as 3σ).
pub const HEADING_SIGMA_RAD: f64 = 1.0 / 3.0 * std::f64::consts::PI / 180.0;

impl Noise {
    /// Noise for `model`, seeded with `seed`.
    pub fn new(model: NoiseModel, seed: u64) -> Self {
        let mut gps = Rng::new(seed.wrapping_mul(3).wrapping_add(1));
        let sigma = model.gps_sigma_m();
        let gps_error = match model {
            NoiseModel::None => (0.0, 0.0),
            _ => (gps.gaussian() * sigma, gps.gaussian() * sigma),
        };
        Self {
            model,
            range: Rng::new(seed.wrapping_mul(3)),
            gps,
            heading: Rng::new(seed.wrapping_mul(3).wrapping_add(2)),
            // Not of the form 3·seed + k, so no other seed's streams coincide with it.
            outlier: Rng::new(seed.rotate_left(32) ^ 0x0D15_EA5E_0BAD_CAFE),
            gps_error,
            run_left: 0,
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
            NoiseModel::Datasheet | NoiseModel::Harsh => {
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
        let s = self.model.gps_sigma_m() * (1.0 - a * a).sqrt();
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
            NoiseModel::Harsh => {
                HARSH_HEADING_BIAS_RAD
                    + (self.heading.gaussian() * HEADING_SIGMA_RAD)
                        .clamp(-3.0 * HEADING_SIGMA_RAD, 3.0 * HEADING_SIGMA_RAD)
            }
        }
    }

    /// One URG step's reading for a true range of `true_m` metres (`None`: no surface within
    /// the URG's 5.6 m): the range error of [`Noise::range`], and under harsh noise the outliers
    /// and error-code runs of the module docs. Call once per step, in step order.
    pub fn urg_step(&mut self, true_m: Option<f64>) -> UrgStep {
        if self.model == NoiseModel::Harsh {
            if self.run_left > 0 {
                self.run_left -= 1;
                return UrgStep::Code(HARSH_RUN_CODE);
            }
            let u = self.outlier.uniform();
            if u < HARSH_RUN_START_P {
                let (lo, hi) = HARSH_RUN_STEPS;
                let len = lo + (self.outlier.uniform() * f64::from(hi - lo + 1)) as u32;
                self.run_left = len.min(hi) - 1;
                return UrgStep::Code(HARSH_RUN_CODE);
            }
            if u < HARSH_RUN_START_P + HARSH_DROP_P {
                return UrgStep::NoReturn;
            }
            if u < HARSH_RUN_START_P + HARSH_DROP_P + HARSH_SHORT_RETURN_P {
                let far = true_m.unwrap_or(URG_LIMIT_M).max(HARSH_SHORT_MIN_M);
                let r = HARSH_SHORT_MIN_M + self.outlier.uniform() * (far - HARSH_SHORT_MIN_M);
                return UrgStep::Range(r);
            }
        }
        match true_m {
            Some(d) => UrgStep::Range(self.range(d)),
            None => UrgStep::NoReturn,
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

    #[test]
    fn harsh_errors_have_the_stated_size() {
        let m = NoiseModel::Harsh;
        assert_eq!(m.wheel_slip(), 0.05);
        assert_eq!(m.wheel_grip_bias(), [0.03, 0.0, 0.0, 0.0]);
        assert!((m.gps_sigma_m() - 4.2466).abs() < 1e-3);
        // Heading: +3 degrees bias, datasheet spread around it.
        let mut n = Noise::new(m, 5);
        let k = 20000;
        let h: Vec<f64> = (0..k).map(|_| n.heading_error()).collect();
        let mean = h.iter().sum::<f64>() / k as f64;
        assert!(
            (mean.to_degrees() - 3.0).abs() < 0.02,
            "{}",
            mean.to_degrees()
        );
        assert!(h
            .iter()
            .all(|e| (e - HARSH_HEADING_BIAS_RAD).abs() <= 3.0 * HEADING_SIGMA_RAD + 1e-12));
        // GPS: 5 m CEP over seeds.
        let mut radial: Vec<f64> = (0..600)
            .map(|seed| {
                let (a, b) = Noise::new(m, seed).gps_error(1.0);
                a.hypot(b)
            })
            .collect();
        radial.sort_by(f64::total_cmp);
        let cep = radial[radial.len() / 2];
        assert!((cep - 5.0).abs() < 0.6, "CEP {cep}");
        // URG: 1 % short returns, 1 % dropped, runs of code 7 on about 0.01 % of steps.
        let mut n = Noise::new(m, 9);
        let steps = 682 * 2000;
        let (mut short, mut dropped, mut coded, mut runs, mut in_run) = (0, 0, 0, 0, false);
        for _ in 0..steps {
            match n.urg_step(Some(3.0)) {
                UrgStep::Range(r) if r < 2.8 => {
                    assert!(r >= HARSH_SHORT_MIN_M);
                    short += 1;
                    in_run = false;
                }
                UrgStep::Range(_) => in_run = false,
                UrgStep::NoReturn => {
                    dropped += 1;
                    in_run = false;
                }
                UrgStep::Code(c) => {
                    assert_eq!(c, HARSH_RUN_CODE);
                    coded += 1;
                    runs += usize::from(!in_run);
                    in_run = true;
                }
            }
        }
        let share = |c: usize| c as f64 / steps as f64;
        // Short returns below 2.8 m are 2.75/2.95 of all short returns.
        assert!(
            (share(short) - 0.01 * 2.75 / 2.95).abs() < 0.001,
            "{}",
            share(short)
        );
        assert!((share(dropped) - 0.01).abs() < 0.001, "{}", share(dropped));
        let mean_run = coded as f64 / runs as f64;
        assert!((15.0..=30.0).contains(&mean_run), "{mean_run}");
        assert!(
            (share(runs) - HARSH_RUN_START_P).abs() < 0.00004,
            "{}",
            share(runs)
        );
        // No return stays no return, apart from spurious short ones below 5.6 m.
        let mut n = Noise::new(m, 2);
        for _ in 0..10000 {
            if let UrgStep::Range(r) = n.urg_step(None) {
                assert!(r < 5.6);
            }
        }
    }

    #[test]
    fn harsh_is_deterministic_and_datasheet_ignores_the_outlier_stream() {
        let mut a = Noise::new(NoiseModel::Harsh, 3);
        let mut b = Noise::new(NoiseModel::Harsh, 3);
        for _ in 0..5000 {
            assert_eq!(a.urg_step(Some(2.0)), b.urg_step(Some(2.0)));
            assert_eq!(a.gps_error(0.01), b.gps_error(0.01));
            assert_eq!(a.heading_error(), b.heading_error());
        }
        let mut d = Noise::new(NoiseModel::Datasheet, 3);
        let mut e = Noise::new(NoiseModel::Datasheet, 3);
        for _ in 0..1000 {
            assert_eq!(d.urg_step(Some(2.0)), UrgStep::Range(e.range(2.0)));
        }
    }
}
