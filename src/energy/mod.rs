//! Metabolic energy (§2.6, Eq. 26–32): per-muscle maintenance heat, shortening heat and
//! mechanical work, the basal rate, totals and running integrals.
//!
//! Rates are computed with the muscle state the frame's tension was computed with (the
//! previous step's lengths and velocity, §2.5), so `F^CE` in Eq. 29 is the force of the
//! solve. Integrals are trapezoidal over the frame times: `E += ½(P_prev + P)·dt`.
//!
//! Units. Eq. 27: `w_n` kg × ε^M W/kg → W. Eq. 28 as printed (ε^S in W·s/m = N, times
//! `F̄_n` N, times m/s) is not a power; it is one when ε^S is read as dimensionless — heat
//! per unit of `F̄ k q · |L̇^CE|`, i.e. W·s/m *per newton of maximum force*, Hill's
//! shortening-heat coefficient `a/F̄ ≈ 0.2–0.35` — which is what we implement. Eq. 30:
//! `0.685 W + 29.8` with W the body mass in kg gives watts (77.8 W for 70 kg).
//!
//! Lengthening. Eq. 28–29 as printed: a lengthening muscle (`L̇^CE ≥ 0`) has no shortening
//! heat and no work — negative work is neither credited nor charged (Umberger-type models
//! credit part of it); we keep the paper's rule.
//!
//! Magnitudes on real walking (`tests/real_walk_muscles.rs`, OpenSim walk, `gait` variant,
//! 1.12–1.14 m/s): 3.97–4.04 W/kg against Ralston's 3.70–3.76 (ratio 1.07–1.08); basal 1.10,
//! maintenance 0.71, shortening 0.48, work 1.68 W/kg. With the paper's ball knees
//! ([`crate::tension::MuscleAxes::Ball`]) the co-contraction that balances knee ab-adduction
//! and rotation raises every term (5.58 W/kg, ratio 1.5). The work is ~58 % of the muscles'
//! energy, above the ~25–40 % efficiency of muscle. Two contributors, both the paper's and
//! left as they are: with a constant pennation, Eq. 16–17 give
//! `F^CE·L̇^CE = F^T·L̇^MT / cos²ᾱ` (up to +22 % at 25°, not power-consistent); and between
//! frames the contractile element takes the whole musculotendon shortening (the tendon's
//! recoil is not differentiated, [`crate::muscle::StateUpdate::Predicted`]), so the
//! long-tendoned calf muscles do their push-off work in the CE.

use crate::muscle::{active_states, force_length, MuscleParams, MuscleState};
use crate::{Error, Result};

/// Maintenance-heat coefficients ε^M of SO, FO, FG (Eq. 27), W/kg.
pub const MAINTENANCE_HEAT: [f64; 3] = [26.4, 55.8, 97.5];
/// Shortening-heat coefficients ε^S of SO, FO, FG (Eq. 28), dimensionless (module notes).
pub const SHORTENING_HEAT: [f64; 3] = [0.20, 0.35, 0.35];

/// Energy rates of one muscle in one frame, W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyRates {
    /// Maintenance heat rate (Eq. 27), W.
    pub maintenance: f64,
    /// Shortening heat rate (Eq. 28), W.
    pub shortening: f64,
    /// Mechanical work rate (Eq. 29), W.
    pub work: f64,
}

impl EnergyRates {
    /// Sum of the three, W.
    pub fn total(&self) -> f64 {
        self.maintenance + self.shortening + self.work
    }
    fn add_scaled(&mut self, o: &EnergyRates, s: f64) {
        self.maintenance += s * o.maintenance;
        self.shortening += s * o.shortening;
        self.work += s * o.work;
    }
}

/// Rates of one muscle at active state `q`, with `state` the one its tension was computed
/// with (Eq. 27–29). `k(ξ)` is clamped at 0 as in the tension.
pub fn muscle_rates(p: &MuscleParams, state: &MuscleState, q: f64) -> EnergyRates {
    let qn = active_states(q); // Eq. 10
    let k = force_length(state.xi(p)).max(0.0);
    let mut maintenance = 0.0;
    let mut short_sum = 0.0;
    for n in 0..3 {
        maintenance += p.fibre_mass[n] * MAINTENANCE_HEAT[n] * k * qn[n]; // Eq. 27
        short_sum += SHORTENING_HEAT[n] * p.max_fibre_force[n] * k * qn[n];
    }
    let v = state.l_ce_dot;
    let (shortening, work) = if v < 0.0 {
        (-v * short_sum, -v * state.contractile_force(p, q)) // Eq. 28, Eq. 29
    } else {
        (0.0, 0.0)
    };
    EnergyRates {
        maintenance,
        shortening,
        work,
    }
}

/// Basal metabolic rate `0.685 W + 29.8` (Eq. 30), W, for body mass `W` in kg.
pub fn basal_rate(body_mass: f64) -> f64 {
    0.685 * body_mass + 29.8 // Eq. 30
}

/// Running energy account of a run, carried by the fold (Eq. 26).
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyState {
    /// Body mass, kg.
    pub body_mass: f64,
    /// Time of the last frame, s (`None` before the first).
    pub last_time: Option<f64>,
    /// Rates of the last frame per muscle, W.
    pub last_rates: Vec<EnergyRates>,
    /// Integrated energy per muscle, J.
    pub per_muscle: Vec<EnergyRates>,
    /// Integrated basal energy (Eq. 30), J.
    pub basal: f64,
    /// Integrated muscle energy summed over muscles, J.
    pub muscles: EnergyRates,
    /// Integrated time, s.
    pub elapsed: f64,
}

impl EnergyState {
    /// A fresh account for `n_muscles` muscles and a body of `body_mass` kg.
    pub fn new(body_mass: f64, n_muscles: usize) -> Result<Self> {
        if !(body_mass > 0.0 && body_mass.is_finite()) {
            return Err(Error::BadOption(format!(
                "body mass must be a positive number of kg, got {body_mass}"
            )));
        }
        Ok(EnergyState {
            body_mass,
            last_time: None,
            last_rates: vec![EnergyRates::default(); n_muscles],
            per_muscle: vec![EnergyRates::default(); n_muscles],
            basal: 0.0,
            muscles: EnergyRates::default(),
            elapsed: 0.0,
        })
    }

    /// Add the frame at time `t` (s) with per-muscle rates `rates` (W): trapezoid from the
    /// previous frame. Times must increase strictly. No allocation.
    pub fn accumulate(&mut self, t: f64, rates: &[EnergyRates]) -> Result<()> {
        if rates.len() != self.per_muscle.len() {
            return Err(Error::BadOption(format!(
                "energy: {} muscle rates for an account of {} muscles",
                rates.len(),
                self.per_muscle.len()
            )));
        }
        if !t.is_finite() || rates.iter().any(|r| !r.total().is_finite()) {
            return Err(Error::BadOption(format!(
                "energy: non-finite time or rate at t = {t} s"
            )));
        }
        if let Some(t0) = self.last_time {
            let dt = t - t0;
            if dt <= 0.0 {
                return Err(Error::BadOption(format!(
                    "energy: frame times must increase strictly (t = {t} s after {t0} s)"
                )));
            }
            let basal = basal_rate(self.body_mass);
            self.basal += basal * dt; // trapezoid of a constant rate
            for ((acc, prev), cur) in self.per_muscle.iter_mut().zip(&self.last_rates).zip(rates) {
                acc.add_scaled(prev, 0.5 * dt);
                acc.add_scaled(cur, 0.5 * dt);
                self.muscles.add_scaled(prev, 0.5 * dt);
                self.muscles.add_scaled(cur, 0.5 * dt);
            }
            self.elapsed += dt;
        }
        self.last_rates.copy_from_slice(rates);
        self.last_time = Some(t);
        Ok(())
    }

    /// Total energy so far (Eq. 26), J.
    pub fn total(&self) -> f64 {
        self.muscles.total() + self.basal
    }

    /// Total energy so far per kg of body mass, J/kg.
    pub fn total_per_kg(&self) -> f64 {
        self.total() / self.body_mass
    }

    /// Total rate of the last frame (muscles + basal), W.
    pub fn rate(&self) -> f64 {
        self.last_rates.iter().map(|r| r.total()).sum::<f64>() + basal_rate(self.body_mass)
    }

    /// Total rate of the last frame per kg of body mass, W/kg.
    pub fn rate_per_kg(&self) -> f64 {
        self.rate() / self.body_mass
    }

    /// Mean total rate over the integrated time, W (0 before two frames).
    pub fn mean_rate(&self) -> f64 {
        if self.elapsed > 0.0 {
            self.total() / self.elapsed
        } else {
            0.0
        }
    }
}

/// Calories (thermochemical) to joules.
const CAL_TO_J: f64 = 4.184;

/// Ralston's regression of the gross metabolic rate of level walking (Ralston 1958, the
/// comparison of the paper's Fig. 5): `E = 29 + 0.0053 v²` cal·kg⁻¹·min⁻¹ with the walking
/// speed `v` in m/min.
pub fn ralston_cal_per_kg_min(speed_m_per_min: f64) -> f64 {
    29.0 + 0.0053 * speed_m_per_min * speed_m_per_min
}

/// [`ralston_cal_per_kg_min`] in SI: walking speed in m/s in, W/kg out
/// (`× 4.184 J/cal / 60 s/min`; 1.3 m/s → 4.27 W/kg).
pub fn ralston_w_per_kg(speed_m_s: f64) -> f64 {
    ralston_cal_per_kg_min(60.0 * speed_m_s.abs()) * CAL_TO_J / 60.0
}
