//! Energy (Eq. 26–32): hand-computed rates, the trapezoidal account, and the basal-only case
//! with zero required torque through the recruitment.

use bodyload::energy::*;
use bodyload::muscle::*;
use bodyload::recruitment::{
    solve, RecruitmentProblem, SolveOptions, Status, Workspace, DEFAULT_RESERVE_WEIGHT,
};

fn ta() -> MuscleParams {
    MuscleParams::from_table(&table3()[0], 0.35, &MuscleOptions::default()).unwrap()
}

/// Eq. 27 by hand, tibialis anterior, q = 1, ξ = 1 (k = 1.000267): fibre mass 0.129948 kg ×
/// (0.7·26.4 + 0.1·55.8 + 0.2·97.5) W/kg = 0.129948·43.56 = 5.660535 W, × k = 5.662046 W.
/// Isometric → no shortening heat, no work. Tolerance 1e-5 relative.
#[test]
fn maintenance_heat_hand_point() {
    let p = ta();
    let s = MuscleState::relaxed(&p, 0.0); // ξ = 1, velocity 0
    let r = muscle_rates(&p, &s, 1.0);
    assert!(
        (r.maintenance - 5.662046).abs() < 1e-5 * 5.66,
        "{}",
        r.maintenance
    );
    assert_eq!(r.shortening, 0.0);
    assert_eq!(r.work, 0.0);
}

/// Eq. 28–29 by hand, tibialis anterior shortening at 0.3 m/s, q = 1, ξ = 1:
/// shortening heat = 0.3 × k × (0.20·476 + 0.35·85 + 0.35·204) N = 0.3·k·196.35 = 58.905·k W
/// (F̄_SO = 1700 mm²·0.7·0.4 N/mm² = 476 N, F̄_FO = 85 N, F̄_FG = 204 N); work = 0.3 m/s × F^CE
/// with F^CE = Σ F̄_n k h_n(−0.1, 1) (Eq. 11, 14). Lengthening (+0.3 m/s): both are 0.
/// Tolerance 1e-9 relative.
#[test]
fn shortening_heat_and_work_hand_point() {
    let p = ta();
    let mut s = MuscleState::relaxed(&p, 0.0);
    s.l_ce_dot = -0.3;
    let k = force_length(1.0);
    let r = muscle_rates(&p, &s, 1.0);
    assert!(
        (r.shortening - 58.905 * k).abs() < 1e-9 * 58.9,
        "{}",
        r.shortening
    );
    let fce: f64 = (0..3)
        .map(|n| [476.0, 85.0, 204.0][n] * k * force_velocity(n, -0.1, 1.0))
        .sum();
    assert!(
        (r.work - 0.3 * fce).abs() < 1e-9 * r.work,
        "{} vs {}",
        r.work,
        0.3 * fce
    );
    s.l_ce_dot = 0.3;
    let r = muscle_rates(&p, &s, 1.0);
    assert_eq!((r.shortening, r.work), (0.0, 0.0));
}

/// Trapezoidal account: a rate rising linearly 2t W over [0, 1] s in uneven steps integrates
/// exactly (trapezoid is exact for linear) to 1 J, to 1e-12; plus basal (0.685·70 + 29.8) W
/// × 1 s; times must increase.
#[test]
fn trapezoid_is_exact_for_linear_rates() {
    let mut e = EnergyState::new(70.0, 1).unwrap();
    let times = [0.0, 0.1, 0.25, 0.3, 0.7, 1.0];
    for t in times {
        let r = EnergyRates {
            maintenance: 2.0 * t,
            shortening: 0.0,
            work: 0.0,
        };
        e.accumulate(t, &[r]).unwrap();
    }
    assert!((e.muscles.maintenance - 1.0).abs() < 1e-12);
    let basal = 0.685 * 70.0 + 29.8;
    assert!((e.total() - (1.0 + basal)).abs() < 1e-12 * basal);
    assert!((e.rate() - (2.0 + basal)).abs() < 1e-12);
    assert!(e.accumulate(1.0, &[EnergyRates::default()]).is_err());
}

/// Zero required torque and zero passive force (all muscles relaxed at natural length, so
/// Eq. 15 gives exactly 0): the recruitment gives q = 0 exactly for every muscle, and over
/// 2 s at 100 Hz the energy equals the basal term (0.685 W + 29.8) × t, to 1e-12 relative
/// (floating-point summation of the steps).
#[test]
fn zero_torque_energy_is_basal() {
    let ps: Vec<MuscleParams> = table3()
        .iter()
        .map(|r| MuscleParams::from_table(r, 0.4, &MuscleOptions::default()).unwrap())
        .collect();
    let states: Vec<MuscleState> = ps.iter().map(|p| MuscleState::relaxed(p, 0.0)).collect();
    let fns: Vec<TensionCoeffs> = ps
        .iter()
        .zip(&states)
        .map(|(p, s)| s.tension_coeffs(p))
        .collect();
    assert!(fns.iter().all(|f| f.c == 0.0));
    let so: Vec<f64> = ps.iter().map(|p| p.so_percent()).collect();
    let n = ps.len();
    let d = 3;
    let arms: Vec<f64> = (0..n * d).map(|i| 0.01 * ((i % 7) as f64 - 3.0)).collect();
    let torques = [0.0; 3];
    let pr = RecruitmentProblem {
        n_dof: d,
        moment_arms: &arms,
        torques: &torques,
        force_fns: &fns,
        so_ratio: &so,
        reserve_weight: DEFAULT_RESERVE_WEIGHT,
    };
    let sol = solve(&pr, &SolveOptions::default(), None, &mut Workspace::new()).unwrap();
    assert_eq!(sol.status, Status::Optimal);
    assert!(sol.q.iter().all(|q| *q == 0.0), "{:?}", sol.q);
    let body = 70.0;
    let mut e = EnergyState::new(body, n).unwrap();
    let mut rates = vec![EnergyRates::default(); n];
    for i in 0..=200 {
        let t = i as f64 * 0.01;
        for m in 0..n {
            rates[m] = muscle_rates(&ps[m], &states[m], sol.q[m]);
        }
        e.accumulate(t, &rates).unwrap();
    }
    let expected = (0.685 * body + 29.8) * 2.0;
    assert_eq!(e.muscles.total(), 0.0);
    assert!(
        (e.total() - expected).abs() <= 1e-12 * expected,
        "{} vs {expected}",
        e.total()
    );
    assert!((e.rate_per_kg() - (0.685 * body + 29.8) / body).abs() < 1e-15);
}
