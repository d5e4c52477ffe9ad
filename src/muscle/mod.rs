//! The four-element Hill-type muscle of the paper (§2.4, Eq. 10–20; Eq. 31–32).
//!
//! A musculotendon unit is a tendon T in series with a muscle fibre of length `L^M`; the
//! fibre is a contractile element CE in series with a series elastic element SE
//! (`L^M = L^CE + L^SE`, Eq. 20), and a parallel elastic element PE acts on the whole fibre
//! (a function of `L^M`, Eq. 15). The tension along the tendon is the fibre force times
//! `cos ᾱ` (Eq. 16) with a constant pennation angle.
//!
//! For a fixed [`MuscleState`] (lengths and contractile velocity of the previous step, as the
//! paper assumes in §2.5) the tension is `F(q) = a·q + b·q^1.54 + c` with `a, b, c ≥ 0`
//! ([`TensionCoeffs`]): `a` from the slow fibres, `b` from the fast ones (Eq. 10), `c` the
//! passive force. The recruitment ([`crate::recruitment`]) uses that decomposition.
//!
//! ## Decisions where the paper is silent or wrong (each documented at its place)
//!
//! * Natural lengths. The model's data are ratios (Table 3); [`MuscleParams::from_table`] turns
//!   them into lengths with the natural musculotendon length `L̄^MT` (the length in the
//!   standing posture, from the muscle geometry). Eq. 17 is written in changes
//!   (`ΔL^MT − ΔL^T`), so the model never needs `L̄^MT = L̄^T + L̄^M cos ᾱ`; Table 3 does not
//!   satisfy it anyway (soleus 0.90, vastus medialis 0.38, biceps femoris 0.59, rectus
//!   femoris 0.50 of `L̄^MT`; the rest is aponeurosis the model does not represent), and we do
//!   not enforce it.
//! * SE slack length `L̄^SE`. The paper gives no value. Eq. 19 measures the SE stretch in units
//!   of `L̄^M`, so only the stretch matters; we take `L̄^SE = f·L̄^M` with `f` =
//!   [`MuscleOptions::se_slack_fraction`] (default 0: the SE is a pure compliance inside the
//!   fibre), and `L̄^CE = L̄^M − L̄^SE`, so a relaxed fibre at natural length has `ξ = 1`.
//! * Tendon strain. With Table 3's tendon areas Eq. 18 gives, at maximum isometric force,
//!   a soleus tendon strain of 7857 N / (1400 N/mm² · 17 mm²) = 33 % (tendons fail at ~10 %;
//!   the real Achilles tendon is ~70–90 mm²); the fibre would then have to shorten by more
//!   than its own length. Other rows are sane (tibialis anterior 2.7 %, vastus medialis
//!   6.6 %, rectus femoris 6.1 %, gluteus maximus 1.5 %). Fix: the effective tendon area is
//!   `max(Ā^T, F̄^T/(1400 N/mm² · ε_max))` with ε_max = [`MuscleOptions::max_tendon_strain`]
//!   (default 5 %, the order of in-vivo tendon strains at maximal effort); `None` keeps the
//!   paper's numbers. Rows with `L̄^T = 0` (no tendon, e.g. iliacus) have `ΔL^T = 0`.
//! * Signs. Eq. 12, 13 and 15 can turn negative far from the natural length or at fast
//!   shortening; a muscle cannot push, so `k`, `h_n` and `F^PE` are clamped at 0 inside
//!   the tension (the raw functions stay available).
//! * `V_max`. Eq. 13's text writes the natural CE length where the maximum contraction
//!   velocity is meant (a typo); `η̇ = L̇^CE / V_max` with [`V_MAX`] = 3.0 m/s.

use crate::{Error, Result};

/// Exponent of the fast fibres' active state (Eq. 10): `q_FO = q_FG = q^1.54`.
pub const FAST_EXPONENT: f64 = 1.54;
/// Maximum contraction velocity `V_max` of Eq. 13, m/s.
pub const V_MAX: f64 = 3.0;
/// Specific tensions λ_n of SO, FO, FG fibres (Eq. 31: 0.4, 0.5, 0.6 N/mm²), in N/m².
pub const SPECIFIC_TENSION: [f64; 3] = [0.4e6, 0.5e6, 0.6e6];
/// Muscle density ρ (Eq. 32), kg/m³.
pub const MUSCLE_DENSITY: f64 = 1050.0;
/// Tendon modulus of Eq. 18 (1400 N/mm²), in Pa.
pub const TENDON_MODULUS: f64 = 1400.0e6;
/// Force–velocity coefficients a1, a2, a3 per fibre type SO, FO, FG (Eq. 13).
pub const FV_A1: [f64; 3] = [3.30, 2.55, 2.55];
/// See [`FV_A1`].
pub const FV_A2: [f64; 3] = [0.997, 0.988, 0.988];
/// See [`FV_A1`].
pub const FV_A3: [f64; 3] = [0.00272, 0.0123, 0.0123];
/// Fibre lengths are kept at or above this fraction of `L̄^M` (and CE lengths of `L̄^CE`) when
/// absurd data would make them shorter; the state's `clamped` flag reports it.
pub const MIN_LENGTH_FRACTION: f64 = 0.2;

/// One row of the paper's Table 3, in the table's units.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// Muscle name.
    pub name: String,
    /// Physiological cross-sectional area `Ā^M`, mm².
    pub pcsa_mm2: f64,
    /// Fibre composition SO, FO, FG, % (sum 100).
    pub ratio_percent: [f64; 3],
    /// `L̄^M / L̄^MT`.
    pub fibre_over_mt: f64,
    /// Pennation angle `ᾱ`, degrees.
    pub pennation_deg: f64,
    /// Tendon cross-sectional area `Ā^T`, mm².
    pub tendon_csa_mm2: f64,
    /// `L̄^T / L̄^MT`.
    pub tendon_over_mt: f64,
}

/// Choices where the paper is silent (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleOptions {
    /// Largest tendon strain at the maximum isometric tension; the tendon area is raised to
    /// reach it. `None` = the paper's areas as given.
    pub max_tendon_strain: Option<f64>,
    /// `L̄^SE / L̄^M`, in [0, 0.5].
    pub se_slack_fraction: f64,
}

impl Default for MuscleOptions {
    fn default() -> Self {
        MuscleOptions {
            max_tendon_strain: Some(0.05),
            se_slack_fraction: 0.0,
        }
    }
}

/// How the muscle state (lengths, CE velocity) that a frame's tension is computed with is
/// obtained.
///
/// *Why not only the paper's way.* [`StateUpdate::Explicit`] is §2.5 as written: the lengths
/// and velocity of the previous step. It is an explicit scheme for a stiff system: for a
/// short-fibred, long-tendoned muscle (soleus: `L̄^M` 4.3 cm, `L̄^T` 33 cm) a change of tension
/// `ΔF` moves the fibre by `L̄^T ΔF/(E Ā^T)` — at 5 kN about 1 cm, a quarter of the fibre —
/// within one frame, so the next frame sees a CE velocity of `±1 m/s` (and a ξ far from 1);
/// `h(η̇)` then drops or rises by a large factor, the recruitment moves the load to or from
/// the muscle, and the tendon recoils the other way: a period-2 oscillation (0 ↔ 5 kN frame to
/// frame on the synthetic walk). [`StateUpdate::Predicted`] (the default) is a
/// predictor–corrector that removes the feedback through the velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StateUpdate {
    /// §2.5 verbatim: lengths and CE velocity of the previous frame; after the solve, the
    /// lengths at this frame (Eq. 17–20) and the backward-difference velocity
    /// ([`MuscleState::update`]).
    Explicit,
    /// Before the solve, the lengths at this frame's `ΔL^MT` with the previous tension held
    /// and the CE velocity of that motion ([`MuscleState::predict`]); after it, the lengths
    /// at the tension found ([`MuscleState::settle`]). The tendon's stretch follows the
    /// tension one frame late, as in the paper, but its recoil is not differentiated into a
    /// velocity.
    #[default]
    Predicted,
}

/// The constant parameters of one muscle, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleParams {
    /// Name, for messages.
    pub name: String,
    /// PCSA `Ā^M`, m².
    pub pcsa: f64,
    /// Fibre fractions `R_n` of SO, FO, FG (sum 1).
    pub fibre_ratio: [f64; 3],
    /// Natural fibre length `L̄^M`, m.
    pub fibre_length: f64,
    /// Natural musculotendon length `L̄^MT`, m.
    pub mt_length: f64,
    /// Natural tendon length `L̄^T`, m.
    pub tendon_length: f64,
    /// Pennation `ᾱ`, rad.
    pub pennation: f64,
    /// Tendon area `Ā^T` as given, m².
    pub tendon_csa: f64,
    /// Tendon area used in Eq. 18 (see [`MuscleOptions::max_tendon_strain`]), m².
    pub tendon_csa_effective: f64,
    /// SE slack length `L̄^SE`, m.
    pub se_slack: f64,
    /// Natural CE length `L̄^CE = L̄^M − L̄^SE`, m.
    pub ce_length: f64,
    /// Maximum isometric fibre forces `F̄_n = Ā^M R_n λ_n` (Eq. 31), N.
    pub max_fibre_force: [f64; 3],
    /// Fibre masses `w_n = Ā^M R_n L̄^M ρ` (Eq. 32), kg.
    pub fibre_mass: [f64; 3],
}

fn bad(name: &str, what: String) -> Error {
    Error::BadModel {
        path: format!("muscle {name}"),
        what,
    }
}

impl MuscleParams {
    /// Build from SI values; derives `F̄_n`, `w_n`, `L̄^SE`, `L̄^CE` and the effective tendon
    /// area. Errors name the muscle and the offending field.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        pcsa: f64,
        fibre_ratio: [f64; 3],
        fibre_length: f64,
        mt_length: f64,
        tendon_length: f64,
        pennation: f64,
        tendon_csa: f64,
        opts: &MuscleOptions,
    ) -> Result<Self> {
        let finite = [
            pcsa,
            fibre_length,
            mt_length,
            tendon_length,
            pennation,
            tendon_csa,
        ]
        .iter()
        .chain(fibre_ratio.iter())
        .all(|v| v.is_finite());
        if !finite {
            return Err(bad(name, "non-finite parameter".into()));
        }
        if pcsa <= 0.0 || fibre_length <= 0.0 || mt_length <= 0.0 {
            return Err(bad(
                name,
                format!("PCSA ({pcsa} m²), fibre length ({fibre_length} m) and musculotendon length ({mt_length} m) must be positive"),
            ));
        }
        if fibre_ratio.iter().any(|r| *r < 0.0)
            || (fibre_ratio.iter().sum::<f64>() - 1.0).abs() > 1e-6
        {
            return Err(bad(
                name,
                format!("fibre ratios {fibre_ratio:?} must be ≥ 0 and sum to 1"),
            ));
        }
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&pennation) {
            return Err(bad(
                name,
                format!("pennation {pennation} rad must be in [0, π/2)"),
            ));
        }
        if tendon_length < 0.0 || tendon_csa < 0.0 || (tendon_length > 0.0 && tendon_csa <= 0.0) {
            return Err(bad(
                name,
                format!("tendon length {tendon_length} m needs a positive tendon area (got {tendon_csa} m²)"),
            ));
        }
        if !(0.0..=0.5).contains(&opts.se_slack_fraction) {
            return Err(bad(name, "se_slack_fraction must be in [0, 0.5]".into()));
        }
        let mut max_fibre_force = [0.0; 3];
        let mut fibre_mass = [0.0; 3];
        for n in 0..3 {
            max_fibre_force[n] = pcsa * fibre_ratio[n] * SPECIFIC_TENSION[n]; // Eq. 31
            fibre_mass[n] = pcsa * fibre_ratio[n] * fibre_length * MUSCLE_DENSITY;
            // Eq. 32
        }
        let max_tension = max_fibre_force.iter().sum::<f64>() * pennation.cos();
        // Departure (module notes): tendon area raised so that Eq. 18 stays below ε_max.
        let tendon_csa_effective = match opts.max_tendon_strain {
            Some(eps) if tendon_length > 0.0 => {
                if !(eps > 0.0 && eps.is_finite()) {
                    return Err(bad(name, "max_tendon_strain must be positive".into()));
                }
                tendon_csa.max(max_tension / (TENDON_MODULUS * eps))
            }
            _ => tendon_csa,
        };
        let se_slack = opts.se_slack_fraction * fibre_length;
        Ok(MuscleParams {
            name: name.to_string(),
            pcsa,
            fibre_ratio,
            fibre_length,
            mt_length,
            tendon_length,
            pennation,
            tendon_csa,
            tendon_csa_effective,
            se_slack,
            ce_length: fibre_length - se_slack,
            max_fibre_force,
            fibre_mass,
        })
    }

    /// Build from a Table 3 row (mm², %, ratios, degrees) and the natural musculotendon
    /// length `L̄^MT` in m: `L̄^M = ratio·L̄^MT`, `L̄^T = ratio·L̄^MT`.
    pub fn from_table(row: &TableRow, mt_length: f64, opts: &MuscleOptions) -> Result<Self> {
        let r = row.ratio_percent;
        Self::new(
            &row.name,
            row.pcsa_mm2 * 1e-6,
            [r[0] / 100.0, r[1] / 100.0, r[2] / 100.0],
            row.fibre_over_mt * mt_length,
            mt_length,
            row.tendon_over_mt * mt_length,
            row.pennation_deg.to_radians(),
            row.tendon_csa_mm2 * 1e-6,
            opts,
        )
    }

    /// `F̄^CE = Σ_n F̄_n` (Eq. 15), N.
    pub fn max_ce_force(&self) -> f64 {
        self.max_fibre_force.iter().sum()
    }

    /// Slow-fibre share `R_SO` in percent, the unit of Eq. 21.
    pub fn so_percent(&self) -> f64 {
        100.0 * self.fibre_ratio[0]
    }
}

/// The paper's Table 3 (leg muscles), in its own units.
pub fn table3() -> Vec<TableRow> {
    type Row = (&'static str, f64, [f64; 3], f64, f64, f64, f64);
    let rows: [Row; 9] = [
        (
            "tibialis_anterior",
            1700.0,
            [70.0, 10.0, 20.0],
            0.208,
            10.0,
            20.0,
            0.8,
        ),
        (
            "soleus",
            18700.0,
            [75.0, 15.0, 10.0],
            0.103,
            15.0,
            17.0,
            0.8,
        ),
        (
            "vastus_medialis",
            6700.0,
            [50.0, 15.0, 35.0],
            0.198,
            25.0,
            32.0,
            0.2,
        ),
        (
            "biceps_femoris_long",
            2700.0,
            [65.0, 10.0, 25.0],
            0.146,
            15.0,
            20.0,
            0.45,
        ),
        (
            "rectus_femoris",
            4300.0,
            [45.0, 15.0, 40.0],
            0.102,
            15.0,
            24.0,
            0.4,
        ),
        ("iliacus", 2300.0, [50.0, 20.0, 30.0], 1.000, 0.0, 0.0, 0.0),
        (
            "adductor_longus",
            2300.0,
            [65.0, 15.0, 20.0],
            1.000,
            0.0,
            0.0,
            0.0,
        ),
        (
            "gluteus_medius",
            2500.0,
            [50.0, 20.0, 30.0],
            0.850,
            0.0,
            20.0,
            0.15,
        ),
        (
            "gluteus_maximus",
            2000.0,
            [50.0, 20.0, 30.0],
            0.900,
            0.0,
            46.0,
            0.1,
        ),
    ];
    rows.iter()
        .map(|&(name, a, r, lm, pen, at, lt)| TableRow {
            name: name.to_string(),
            pcsa_mm2: a,
            ratio_percent: r,
            fibre_over_mt: lm,
            pennation_deg: pen,
            tendon_csa_mm2: at,
            tendon_over_mt: lt,
        })
        .collect()
}

/// Active states of the SO, FO, FG fibres for the muscle's active state `q ∈ [0, 1]` (Eq. 10).
pub fn active_states(q: f64) -> [f64; 3] {
    let fast = q.powf(FAST_EXPONENT);
    [q, fast, fast] // Eq. 10
}

/// Force–length relation `k(ξ)`, ξ = `L^CE / L̄^CE` (Eq. 12), raw (may be < 0 for ξ ≲ 0.58).
pub fn force_length(xi: f64) -> f64 {
    0.32 + 0.71 * (-1.112 * (xi - 1.0)).exp() * (3.722 * (xi - 0.656)).sin() // Eq. 12
}

/// Force–velocity relation `h_n(η̇, ξ)` of fibre type `n` (0 SO, 1 FO, 2 FG) (Eq. 13), with
/// `η̇ = L̇^CE / V_max` (negative when shortening). Raw (may be < 0 at fast shortening).
pub fn force_velocity(n: usize, eta_dot: f64, xi: f64) -> f64 {
    let n = n.min(2);
    (1.0 + (FV_A1[n] * eta_dot).tanh()) / FV_A2[n] - FV_A3[n] * (-2.6 * (xi - 1.0)).exp()
    // Eq. 13
}

/// Parallel elastic force for fibre length `l_m` (Eq. 15), N, raw (slightly negative below
/// the natural length, where the tension clamps it at 0).
pub fn parallel_elastic_force(p: &MuscleParams, l_m: f64) -> f64 {
    0.00159 * p.max_ce_force() * ((5.40 * (l_m - p.fibre_length) / p.fibre_length).exp() - 1.0)
    // Eq. 15
}

/// Series-elastic length for normalised CE force `ζ = F^CE / F̄^CE` (Eq. 19), m.
pub fn se_length(p: &MuscleParams, zeta: f64) -> f64 {
    p.se_slack + p.fibre_length * zeta * (0.21188 - 0.22625 * zeta + 0.08438 * zeta * zeta)
    // Eq. 19
}

/// Tendon elongation `ΔL^T = L̄^T F^T / (1400 N/mm² Ā^T)` (Eq. 18), m (0 without tendon).
pub fn tendon_stretch(p: &MuscleParams, tension: f64) -> f64 {
    if p.tendon_length > 0.0 {
        p.tendon_length * tension / (TENDON_MODULUS * p.tendon_csa_effective) // Eq. 18
    } else {
        0.0
    }
}

/// Tension as a function of the active state for a fixed state:
/// `F^T(q) = a·q + b·q^1.54 + c`, N (Eq. 10–16). All three are ≥ 0, so Eq. 24 (`F ≥ 0`)
/// holds for every `q ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TensionCoeffs {
    /// Slow fibres: `cos ᾱ · F̄_SO k h_SO`, N.
    pub a: f64,
    /// Fast fibres: `cos ᾱ · k (F̄_FO h_FO + F̄_FG h_FG)`, N.
    pub b: f64,
    /// Passive: `cos ᾱ · max(F^PE, 0)`, N.
    pub c: f64,
}

impl TensionCoeffs {
    /// `F(q)`, N.
    #[inline]
    pub fn eval(&self, q: f64) -> f64 {
        self.a * q + self.b * q.powf(FAST_EXPONENT) + self.c
    }
    /// `dF/dq`, N.
    #[inline]
    pub fn deriv(&self, q: f64) -> f64 {
        self.a + self.b * FAST_EXPONENT * q.powf(FAST_EXPONENT - 1.0)
    }
    /// `F(1) − F(0) = a + b`: the active range, N.
    #[inline]
    pub fn active_range(&self) -> f64 {
        self.a + self.b
    }
}

/// The state the fold carries per muscle: lengths and contractile velocity after the last
/// solve. The next frame's tension is computed with them (§2.5).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MuscleState {
    /// Fibre length `L^M`, m.
    pub l_m: f64,
    /// Series-elastic length `L^SE`, m.
    pub l_se: f64,
    /// Contractile length `L^CE`, m.
    pub l_ce: f64,
    /// Contractile velocity `L̇^CE`, m/s (negative when shortening).
    pub l_ce_dot: f64,
    /// Tendon elongation `ΔL^T`, m.
    pub delta_l_t: f64,
    /// Tension of the last solve `F^T`, N.
    pub tension: f64,
    /// Contractile force of the last solve `F^CE`, N.
    pub f_ce: f64,
    /// Active state of the last solve.
    pub q: f64,
    /// True when a length had to be held at [`MIN_LENGTH_FRACTION`] of its natural value.
    pub clamped: bool,
}

impl MuscleState {
    /// `ξ = L^CE / L̄^CE`.
    pub fn xi(&self, p: &MuscleParams) -> f64 {
        self.l_ce / p.ce_length
    }

    /// `η̇ = L̇^CE / V_max`.
    pub fn eta_dot(&self) -> f64 {
        self.l_ce_dot / V_MAX
    }

    /// The decomposition `F(q) = a q + b q^1.54 + c` for this state (Eq. 10–16), with `k`,
    /// `h_n` and `F^PE` clamped at 0 (a muscle cannot push).
    pub fn tension_coeffs(&self, p: &MuscleParams) -> TensionCoeffs {
        let xi = self.xi(p);
        let eta = self.eta_dot();
        let k = force_length(xi).max(0.0);
        let cos = p.pennation.cos();
        let h = |n: usize| force_velocity(n, eta, xi).max(0.0);
        // Eq. 11, 14 with Eq. 10 split into q and q^1.54; Eq. 16 factor cos ᾱ.
        TensionCoeffs {
            a: cos * p.max_fibre_force[0] * k * h(0),
            b: cos * k * (p.max_fibre_force[1] * h(1) + p.max_fibre_force[2] * h(2)),
            c: cos * parallel_elastic_force(p, self.l_m).max(0.0),
        }
    }

    /// Contractile force `F^CE = Σ_n F̄_n k h_n q_n` at this state (Eq. 11, 14), N.
    pub fn contractile_force(&self, p: &MuscleParams, q: f64) -> f64 {
        let c = self.tension_coeffs(p);
        (c.a * q + c.b * q.powf(FAST_EXPONENT)) / p.pennation.cos()
    }

    /// Tension `F^T = (F^CE + F^PE) cos ᾱ` at this state (Eq. 16), N.
    pub fn tension(&self, p: &MuscleParams, q: f64) -> f64 {
        self.tension_coeffs(p).eval(q)
    }

    /// Lengths for a fibre length change given the tension `F^T` and contractile force
    /// `F^CE` (Eq. 17–20); velocity untouched.
    fn set_lengths(&mut self, p: &MuscleParams, delta_l_mt: f64, f_t: f64, f_ce: f64) {
        let cos = p.pennation.cos();
        self.clamped = false;
        self.delta_l_t = tendon_stretch(p, f_t); // Eq. 18
        let mut l_m = p.fibre_length + (delta_l_mt - self.delta_l_t) / cos; // Eq. 17
        if l_m < MIN_LENGTH_FRACTION * p.fibre_length {
            l_m = MIN_LENGTH_FRACTION * p.fibre_length;
            self.clamped = true;
        }
        let zeta = f_ce / p.max_ce_force(); // Eq. 19
        let l_se = se_length(p, zeta);
        let mut l_ce = l_m - l_se; // Eq. 20
        if l_ce < MIN_LENGTH_FRACTION * p.ce_length {
            l_ce = MIN_LENGTH_FRACTION * p.ce_length;
            self.clamped = true;
        }
        self.l_m = l_m;
        self.l_se = l_se;
        self.l_ce = l_ce;
        self.tension = f_t;
        self.f_ce = f_ce;
    }

    /// The relaxed state at the musculotendon length change `ΔL^MT` (Eq. 6): zero activation,
    /// zero velocity, the passive tension solved consistently (fixed point of Eq. 15–20).
    pub fn relaxed(p: &MuscleParams, delta_l_mt: f64) -> Self {
        Self::isometric(p, delta_l_mt, 0.0)
    }

    /// A consistent isometric state (velocity 0) carrying active state `q` at `ΔL^MT`:
    /// the tension `x` with `F(q | lengths(x)) = x`, where `lengths(x)` are Eq. 17–20 for
    /// tension `x` and CE force `x/cos ᾱ − F^PE`. The residual `F(q | lengths(x)) − x` is
    /// ≥ 0 at `x = 0` and < 0 for large `x` (a stretched tendon shortens the fibre, which only
    /// lowers the force), so bisection on `x` finds a root to 1e-12 relative (plain fixed-point
    /// sweeps oscillate for short-fibred, long-tendoned muscles such as the soleus).
    pub fn isometric(p: &MuscleParams, delta_l_mt: f64, q: f64) -> Self {
        let q = q.clamp(0.0, 1.0);
        let cos = p.pennation.cos();
        let at = |x: f64| {
            let mut s = MuscleState {
                q,
                ..Default::default()
            };
            // Passive force at the fibre length this tension gives (Eq. 17–18).
            let l_m = (p.fibre_length + (delta_l_mt - tendon_stretch(p, x)) / cos)
                .max(MIN_LENGTH_FRACTION * p.fibre_length);
            let f_pe = parallel_elastic_force(p, l_m).max(0.0);
            let f_ce = (x / cos - f_pe).max(0.0);
            s.set_lengths(p, delta_l_mt, x, f_ce);
            let r = s.tension(p, q) - x;
            (s, r)
        };
        let (s0, r0) = at(0.0);
        if r0 <= 0.0 {
            return s0;
        }
        let mut hi = 2.0 * (p.max_ce_force() * 2.0 * cos + r0);
        while at(hi).1 >= 0.0 && hi < 1e12 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if at(mid).1 > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-12 * hi {
                break;
            }
        }
        let (mut s, _) = at(0.5 * (lo + hi));
        s.l_ce_dot = 0.0;
        s
    }

    /// The predictor of [`StateUpdate::Predicted`], before the solve of a frame: the lengths at
    /// this frame's musculotendon change `ΔL^MT` (Eq. 17–20) with the tension and contractile
    /// force of the last solve held, and the CE velocity `(L^CE_pred − L^CE_old) / dt` (s, > 0).
    /// Both lengths carry the same forces, so the velocity is the one the motion imposes, free
    /// of the tendon's recoil between two solves (which drives the explicit scheme's period-2
    /// oscillation, see [`StateUpdate`]).
    pub fn predict(&mut self, p: &MuscleParams, delta_l_mt: f64, dt: f64) -> Result<()> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(bad(
                &p.name,
                format!("state prediction needs a positive frame step, got {dt} s"),
            ));
        }
        let old = self.l_ce;
        let (f_t, f_ce) = (self.tension, self.f_ce);
        self.set_lengths(p, delta_l_mt, f_t, f_ce);
        self.l_ce_dot = (self.l_ce - old) / dt; // backward difference at constant force
        Ok(())
    }

    /// The corrector of [`StateUpdate::Predicted`], after the solve: the lengths (Eq. 17–20) at
    /// the same `ΔL^MT` with the tension and CE force the solve found at this (predicted)
    /// state, so the carried lengths agree with the tension; the velocity of the prediction is
    /// kept (it is the velocity the tension was computed with).
    ///
    /// `relaxation` ∈ (0, 1]: the carried forces move by that fraction of the way from the
    /// last carried ones to the solve's (1 = the solve's forces). Below 1 it damps the
    /// remaining frame-to-frame feedback through the lengths (tendon stretch → ξ → `k(ξ)` →
    /// recruitment); it acts as a first-order lag of `dt/relaxation` on the tendon stretch.
    pub fn settle(&mut self, p: &MuscleParams, delta_l_mt: f64, q: f64, relaxation: f64) {
        let w = relaxation.clamp(f64::MIN_POSITIVE, 1.0);
        let f_t = self.tension + w * (self.tension(p, q) - self.tension);
        let f_ce = self.f_ce + w * (self.contractile_force(p, q) - self.f_ce);
        let v = self.l_ce_dot;
        self.set_lengths(p, delta_l_mt, f_t, f_ce);
        self.l_ce_dot = v;
        self.q = q;
    }

    /// The state update after a solve (§2.5 end; Eq. 17–20): with the active state `q` found
    /// for this frame, the tension and CE force are those of the current (previous-step)
    /// state; the new lengths follow from Eq. 17–20 and the CE velocity by the backward
    /// difference `(L^CE_new − L^CE_old) / dt` over the frame step `dt` (s, > 0).
    pub fn update(&mut self, p: &MuscleParams, delta_l_mt: f64, q: f64, dt: f64) -> Result<()> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(bad(
                &p.name,
                format!("state update needs a positive frame step, got {dt} s"),
            ));
        }
        let f_t = self.tension(p, q);
        let f_ce = self.contractile_force(p, q);
        let old = self.l_ce;
        self.set_lengths(p, delta_l_mt, f_t, f_ce);
        self.l_ce_dot = (self.l_ce - old) / dt; // backward difference
        self.q = q;
        Ok(())
    }
}
