//! The four-element muscle (Eq. 10–20, 31–32) at hand-computed points, and the consistency of
//! its state update.

use bodyload::muscle::*;

fn ta() -> MuscleParams {
    // Tibialis anterior of Table 3 with L̄^MT = 0.35 m.
    MuscleParams::from_table(&table3()[0], 0.35, &MuscleOptions::default()).unwrap()
}

/// Eq. 12 by hand: k(0.656) = 0.32 exactly (sin 0); k(1) = 0.32 + 0.71 sin(1.280368)
/// = 0.32 + 0.71·0.958122 = 1.000267; k(1.5) = 0.32 + 0.71·e^(−0.556)·sin(3.141368)
/// = 0.32 + 0.71·0.573498·0.000225 = 0.3200916. Tolerance 1e-5 (hand arithmetic).
#[test]
fn force_length_hand_points() {
    assert!((force_length(0.656) - 0.32).abs() < 1e-12);
    assert!(
        (force_length(1.0) - 1.000267).abs() < 1e-5,
        "{}",
        force_length(1.0)
    );
    assert!(
        (force_length(1.5) - 0.3200916).abs() < 1e-5,
        "{}",
        force_length(1.5)
    );
}

/// Eq. 13 by hand: isometric at ξ = 1: SO 1/0.997 − 0.00272 = 1.000289, FO 1/0.988 − 0.0123
/// = 0.999846; SO shortening at η̇ = −0.5: tanh(−1.65) = −0.928857 → 0.071143/0.997 − 0.00272
/// = 0.068637; FO lengthening η̇ = 0.2 at ξ = 0.8: tanh(0.51) = 0.469945 → 1.469945/0.988 −
/// 0.0123·e^0.52 = 1.487799 − 0.020689 = 1.467110. Tolerance 1e-5.
#[test]
fn force_velocity_hand_points() {
    assert!((force_velocity(0, 0.0, 1.0) - 1.000289).abs() < 1e-5);
    assert!((force_velocity(1, 0.0, 1.0) - 0.999846).abs() < 1e-5);
    assert!((force_velocity(2, 0.0, 1.0) - 0.999846).abs() < 1e-5);
    assert!((force_velocity(0, -0.5, 1.0) - 0.068637).abs() < 1e-5);
    assert!((force_velocity(1, 0.2, 0.8) - 1.467110).abs() < 1e-5);
}

/// Eq. 31 and Eq. 15 by hand for the tibialis anterior: F̄^CE = 1700 mm² × (0.7·0.4 + 0.1·0.5 +
/// 0.2·0.6) N/mm² = 765 N; F^PE(L̄^M) = 0; F^PE(1.1 L̄^M) = 0.00159·765·(e^0.54 − 1) =
/// 1.21635·0.716007 = 0.870914 N; F^PE(1.5 L̄^M) = 1.21635·(e^2.7 − 1) = 16.88259 N.
/// Eq. 32: fibre mass 1700e-6 m² × 0.208·0.35 m × 1050 kg/m³ = 0.129948 kg. Tolerance 1e-5 rel.
#[test]
fn max_force_mass_and_parallel_elastic_hand_points() {
    let p = ta();
    assert!((p.max_ce_force() - 765.0).abs() < 1e-9);
    let lm = p.fibre_length;
    assert_eq!(parallel_elastic_force(&p, lm), 0.0);
    assert!((parallel_elastic_force(&p, 1.1 * lm) - 0.870914).abs() < 1e-5);
    assert!((parallel_elastic_force(&p, 1.5 * lm) - 16.88259).abs() < 1e-4);
    let mass: f64 = p.fibre_mass.iter().sum();
    assert!((mass - 0.129948).abs() < 1e-6, "{mass}");
}

/// Eq. 19 by hand, L̄^SE = 0 (default), L̄^M = 0.0728 m: ζ = 1 → 0.07001 L̄^M = 0.00509673 m;
/// ζ = 0.5 → (0.10594 − 0.0565625 + 0.0105475) L̄^M = 0.059925 L̄^M = 0.00436254 m; ζ = 0 → 0.
/// Tolerance 1e-8 m (hand rounding).
#[test]
fn series_elastic_hand_points() {
    let p = ta();
    assert!((p.fibre_length - 0.0728).abs() < 1e-12);
    assert_eq!(se_length(&p, 0.0), 0.0);
    assert!((se_length(&p, 1.0) - 0.00509673).abs() < 1e-8);
    assert!((se_length(&p, 0.5) - 0.00436254).abs() < 1e-9);
}

/// Eq. 10: q_SO = q, q_FO = q_FG = q^1.54 (0.5^1.54 = 0.343885). Tolerance 1e-6.
#[test]
fn active_states_split() {
    let a = active_states(0.5);
    assert_eq!(a[0], 0.5);
    assert!((a[1] - 0.343885).abs() < 1e-6 && a[1] == a[2]);
}

/// F(q) = a q + b q^1.54 + c equals the assembly of Eq. 11, 14–16 from its parts, for
/// several states and q (independent computation), to 1e-9 relative; a, b, c ≥ 0 (Eq. 24).
#[test]
fn tension_decomposition_matches_assembly() {
    for row in table3() {
        let p = MuscleParams::from_table(&row, 0.4, &MuscleOptions::default()).unwrap();
        for (dl, v) in [(0.0, 0.0), (0.05, -0.2), (-0.03, 0.4), (0.1, -1.0)] {
            let mut s = MuscleState::isometric(&p, dl * p.fibre_length, 0.3);
            s.l_ce_dot = v;
            let c = s.tension_coeffs(&p);
            assert!(c.a >= 0.0 && c.b >= 0.0 && c.c >= 0.0);
            for q in [0.0, 0.2, 0.7, 1.0] {
                let xi = s.l_ce / p.ce_length;
                let k = force_length(xi).max(0.0);
                let qn = active_states(q);
                let fce: f64 = (0..3)
                    .map(|n| {
                        p.max_fibre_force[n] * k * force_velocity(n, v / V_MAX, xi).max(0.0) * qn[n]
                    })
                    .sum();
                let fpe = parallel_elastic_force(&p, s.l_m).max(0.0);
                let ft = (fce + fpe) * p.pennation.cos(); // Eq. 16
                assert!(
                    (c.eval(q) - ft).abs() <= 1e-9 * ft.max(1.0),
                    "{} q {q}",
                    p.name
                );
                assert!((s.contractile_force(&p, q) - fce).abs() <= 1e-9 * fce.max(1.0));
            }
        }
    }
}

/// Table 3 check (module notes): with the paper's tendon areas the soleus tendon would strain
/// F̄ cos 15° / (1400 N/mm² · 17 mm²) = 8134.5·0.965926/23800 = 33.0 % at maximal force; the
/// default option raises the area so the strain is 5 %, and `None` keeps the paper's value.
#[test]
fn soleus_tendon_strain_paper_vs_fix() {
    let row = &table3()[1];
    let paper = MuscleParams::from_table(
        row,
        0.3,
        &MuscleOptions {
            max_tendon_strain: None,
            ..Default::default()
        },
    )
    .unwrap();
    let fixed = MuscleParams::from_table(row, 0.3, &MuscleOptions::default()).unwrap();
    let fmax = paper.max_ce_force() * paper.pennation.cos();
    assert!((paper.max_ce_force() - 8134.5).abs() < 1e-6);
    let strain = |p: &MuscleParams| tendon_stretch(p, fmax) / p.tendon_length;
    assert!(
        (strain(&paper) - 0.33014).abs() < 1e-4,
        "{}",
        strain(&paper)
    );
    assert!((strain(&fixed) - 0.05).abs() < 1e-12);
    // Tibialis anterior (2.7 %) is untouched by the fix.
    let t = ta();
    assert_eq!(t.tendon_csa_effective, t.tendon_csa);
}

/// The isometric state is a fixed point of Eq. 17–20 with its own tension: recomputing the
/// lengths from the state's F^T and F^CE reproduces them to 1e-9 m (the bisection is to
/// 1e-12 of the tension; the length sensitivity is ~L̄^T/(1400 N/mm² Ā^T) ≈ 1e-5 m/N), and
/// the velocity is 0.
#[test]
fn isometric_state_is_consistent() {
    for row in table3() {
        let p = MuscleParams::from_table(&row, 0.4, &MuscleOptions::default()).unwrap();
        for (dl, q) in [(0.0, 0.0), (0.05, 0.5), (-0.05, 1.0)] {
            let s = MuscleState::isometric(&p, dl * p.fibre_length, q);
            let ft = s.tension(&p, q);
            let fce = s.contractile_force(&p, q);
            let lm =
                p.fibre_length + (dl * p.fibre_length - tendon_stretch(&p, ft)) / p.pennation.cos(); // Eq. 17–18
            let lse = se_length(&p, fce / p.max_ce_force()); // Eq. 19
            assert!(!s.clamped, "{}", p.name);
            assert!((s.l_m - lm).abs() < 1e-9, "{} {dl} {q}", p.name);
            assert!((s.l_se - lse).abs() < 1e-9);
            assert!((s.l_ce - (lm - lse)).abs() < 1e-9); // Eq. 20
            assert_eq!(s.l_ce_dot, 0.0);
        }
    }
}

/// Tendonless, unpennated, relaxed muscle (iliacus: L̄^T = 0, ᾱ = 0, q = 0, no PE force at
/// and below natural length): shortening the musculotendon by 1 cm in 10 ms shortens the CE
/// by exactly 1 cm, so the backward-difference velocity is −1 m/s (to 1e-12).
#[test]
fn update_velocity_is_backward_difference() {
    let p = MuscleParams::from_table(&table3()[5], 0.15, &MuscleOptions::default()).unwrap();
    let mut s = MuscleState::relaxed(&p, 0.0);
    assert!((s.l_ce - p.ce_length).abs() < 1e-15);
    s.update(&p, -0.01, 0.0, 0.01).unwrap();
    assert!((s.l_ce - (p.ce_length - 0.01)).abs() < 1e-12);
    assert!((s.l_ce_dot + 1.0).abs() < 1e-9, "{}", s.l_ce_dot);
    assert!(s.update(&p, -0.01, 0.0, 0.0).is_err());
}
