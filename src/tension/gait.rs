//! Gait-cycle tools for the muscle results: heel strikes and toe offs from a foot's vertical
//! load, a signal expressed in % of the gait cycle, and the peak and activity window of a
//! curve — what is needed to compare tensions with EMG timing (Inman, Perry) and the energy
//! rate with Ralston's regression ([`crate::energy::ralston_w_per_kg`]).
//!
//! Convention: a cycle runs from one heel strike of a foot to its next (0–100 %); a curve in
//! % of the cycle is sampled at `n` equally spaced points `100 k / (n − 1)`, both ends
//! included (0 % and 100 % are the same instant of two cycles).

use crate::{Error, Result};

/// Kind of a gait event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum GaitEventKind {
    /// The foot's load rises through the threshold (initial contact).
    HeelStrike,
    /// The load falls through the threshold (end of stance).
    ToeOff,
}

/// One gait event of one foot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GaitEvent {
    /// Heel strike or toe off.
    pub kind: GaitEventKind,
    /// Time, s, linearly interpolated between the two samples that straddle the threshold.
    pub time: f64,
}

fn bad(what: String) -> Error {
    Error::BadOption(format!("gait cycle: {what}"))
}

fn check_series(times: &[f64], values: &[f64], what: &str) -> Result<()> {
    if times.len() != values.len() {
        return Err(bad(format!(
            "{what}: {} times but {} values",
            times.len(),
            values.len()
        )));
    }
    for (i, w) in times.windows(2).enumerate() {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
            return Err(bad(format!(
                "{what}: times must increase (sample {} at {} s, then {} s)",
                i, w[0], w[1]
            )));
        }
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!(
            "{what}: value at t = {} s is not finite",
            times[i]
        )));
    }
    Ok(())
}

/// Heel strikes and toe offs of one foot from its vertical load `load` (N, e.g. the vertical
/// force of the plate under that foot) at `times` (s): a heel strike where the load rises
/// through `threshold` (N; 20 N is the usual no-load threshold), a toe off where it falls
/// through it. A recording that starts in stance has no heel strike before its first toe off.
pub fn gait_events(times: &[f64], load: &[f64], threshold: f64) -> Result<Vec<GaitEvent>> {
    check_series(times, load, "foot load")?;
    if !threshold.is_finite() {
        return Err(bad(format!("threshold {threshold} N is not finite")));
    }
    let mut out = Vec::new();
    for i in 1..load.len() {
        let (a, b) = (load[i - 1] - threshold, load[i] - threshold);
        let kind = if a < 0.0 && b >= 0.0 {
            GaitEventKind::HeelStrike
        } else if a >= 0.0 && b < 0.0 {
            GaitEventKind::ToeOff
        } else {
            continue;
        };
        let s = a / (a - b);
        out.push(GaitEvent {
            kind,
            time: times[i - 1] + s * (times[i] - times[i - 1]),
        });
    }
    Ok(out)
}

/// The complete cycles `(start, end)` (s) between consecutive heel strikes of `events`.
pub fn gait_cycles(events: &[GaitEvent]) -> Vec<(f64, f64)> {
    let strikes: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == GaitEventKind::HeelStrike)
        .map(|e| e.time)
        .collect();
    strikes.windows(2).map(|w| (w[0], w[1])).collect()
}

/// Toe off of a cycle in % of it (the stance phase), if the events hold one inside it.
pub fn toe_off_percent(events: &[GaitEvent], cycle: (f64, f64)) -> Option<f64> {
    events
        .iter()
        .find(|e| e.kind == GaitEventKind::ToeOff && e.time > cycle.0 && e.time < cycle.1)
        .map(|e| 100.0 * (e.time - cycle.0) / (cycle.1 - cycle.0))
}

/// `values` (at `times`) over one `cycle`, resampled linearly at `n ≥ 2` points 0…100 %.
/// The cycle must lie within the samples.
pub fn in_gait_cycle(
    times: &[f64],
    values: &[f64],
    cycle: (f64, f64),
    n: usize,
) -> Result<Vec<f64>> {
    check_series(times, values, "signal")?;
    let (t0, t1) = cycle;
    if n < 2
        || t1.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater)
        || times.is_empty()
        || t0 < times[0]
        || t1 > times[times.len() - 1]
    {
        return Err(bad(format!(
            "cycle {t0}…{t1} s with {n} points must lie within the samples ({}…{} s) and n ≥ 2",
            times.first().copied().unwrap_or(f64::NAN),
            times.last().copied().unwrap_or(f64::NAN)
        )));
    }
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let t = t0 + (t1 - t0) * k as f64 / (n - 1) as f64;
        while j + 2 < times.len() && times[j + 1] < t {
            j += 1;
        }
        let (ta, tb) = (times[j], times[j + 1]);
        let s = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
        out.push(values[j] + s * (values[j + 1] - values[j]));
    }
    Ok(out)
}

/// The mean over `cycles` of [`in_gait_cycle`] (the ensemble average of a tension curve).
pub fn mean_gait_cycle(
    times: &[f64],
    values: &[f64],
    cycles: &[(f64, f64)],
    n: usize,
) -> Result<Vec<f64>> {
    if cycles.is_empty() {
        return Err(bad(
            "no complete cycle (two heel strikes of the foot are needed)".into(),
        ));
    }
    let mut mean = vec![0.0; n];
    for &c in cycles {
        for (m, v) in mean.iter_mut().zip(in_gait_cycle(times, values, c, n)?) {
            *m += v / cycles.len() as f64;
        }
    }
    Ok(mean)
}

/// Peak and activity of a curve in % of the gait cycle.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActivityWindow {
    /// Where the curve peaks, % of the cycle.
    pub peak_percent: f64,
    /// The peak value (the curve's unit).
    pub peak: f64,
    /// The intervals `(start, end)` in % where the curve is at or above `fraction × peak`.
    /// An interval that runs through 100 % into 0 % is one interval with `start > end`.
    pub active: Vec<(f64, f64)>,
}

impl ActivityWindow {
    /// Whether `percent` lies in one of the active intervals.
    pub fn is_active_at(&self, percent: f64) -> bool {
        self.active.iter().any(|&(a, b)| {
            if a <= b {
                percent >= a && percent <= b
            } else {
                percent >= a || percent <= b
            }
        })
    }
}

/// The peak of `curve` (sampled at `100 k / (n − 1)` %, [`in_gait_cycle`]) and the intervals
/// where it is at or above `fraction` (0…1) of the peak — the "on" windows of an EMG-like
/// comparison. The cycle is periodic: the last point (100 %) is the first (0 %), so an
/// interval running through heel strike is returned once, wrapped.
pub fn activity_window(curve: &[f64], fraction: f64) -> Result<ActivityWindow> {
    let n = curve.len();
    if n < 3 || !(0.0..=1.0).contains(&fraction) || curve.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!(
            "activity window needs ≥ 3 finite points and a fraction in [0, 1] (got {n} points, {fraction})"
        )));
    }
    let pct = |k: usize| 100.0 * k as f64 / (n - 1) as f64;
    let (kp, peak) =
        curve.iter().enumerate().fold(
            (0, f64::MIN),
            |(k, m), (i, &v)| if v > m { (i, v) } else { (k, m) },
        );
    let on: Vec<bool> = curve[..n - 1]
        .iter()
        .map(|&v| v >= fraction * peak)
        .collect();
    let m = on.len();
    let mut active = Vec::new();
    if on.iter().all(|&b| b) {
        active.push((0.0, 100.0));
    } else {
        // Start scanning just after an "off" sample so wrapped intervals come out whole.
        let off = on.iter().position(|&b| !b).unwrap_or(0);
        let mut start: Option<usize> = None;
        for s in 1..=m {
            let k = (off + s) % m;
            match (on[k], start) {
                (true, None) => start = Some(k),
                (false, Some(a)) => {
                    active.push((pct(a), pct((k + m - 1) % m)));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(a) = start {
            active.push((pct(a), pct((off + m - 1) % m)));
        }
    }
    Ok(ActivityWindow {
        peak_percent: pct(kp),
        peak,
        active,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Events of a trapezoidal load: exact crossing times by linear interpolation (1e-12 s).
    #[test]
    fn events_of_a_trapezoid() {
        let times: Vec<f64> = (0..=20).map(|i| i as f64 * 0.1).collect();
        // 0 N until 0.3 s, ramps to 1000 N by 0.5 s, holds, falls to 0 between 1.2 and 1.4 s.
        let load: Vec<f64> = times
            .iter()
            .map(|&t: &f64| {
                if t <= 0.3 {
                    0.0
                } else if t < 0.5 {
                    (t - 0.3) / 0.2 * 1000.0
                } else if t <= 1.2 {
                    1000.0
                } else if t < 1.4 {
                    (1.4 - t) / 0.2 * 1000.0
                } else {
                    0.0
                }
            })
            .collect();
        let ev = gait_events(&times, &load, 100.0).unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[0].kind, GaitEventKind::HeelStrike);
        assert!((ev[0].time - 0.32).abs() < 1e-12);
        assert_eq!(ev[1].kind, GaitEventKind::ToeOff);
        assert!((ev[1].time - 1.38).abs() < 1e-12);
        assert!(gait_events(&times, &load[1..], 20.0).is_err());
    }

    /// A sine over one cycle: resampling a linear function is exact; the peak of
    /// `sin(2π p/100)` is at 25 % and its half-maximum window is 1/12…5/12 of the cycle
    /// (to the 1 % grid); a window through heel strike is returned once, wrapped.
    #[test]
    fn cycle_resampling_and_windows() {
        let times: Vec<f64> = (0..=300).map(|i| i as f64 * 0.01).collect();
        let lin: Vec<f64> = times.iter().map(|t| 2.0 * t + 1.0).collect();
        let c = in_gait_cycle(&times, &lin, (0.5, 1.5), 11).unwrap();
        for (k, v) in c.iter().enumerate() {
            assert!((v - (2.0 * (0.5 + 0.1 * k as f64) + 1.0)).abs() < 1e-12);
        }
        let curve: Vec<f64> = (0..=100)
            .map(|k| (std::f64::consts::TAU * k as f64 / 100.0).sin())
            .collect();
        let w = activity_window(&curve, 0.5).unwrap();
        assert_eq!(w.peak_percent, 25.0);
        assert_eq!(w.active.len(), 1);
        let (a, b) = w.active[0];
        assert!((a - 100.0 / 12.0).abs() <= 1.0 && (b - 500.0 / 12.0).abs() <= 1.0);
        let shifted: Vec<f64> = (0..=100)
            .map(|k| (std::f64::consts::TAU * (k as f64 / 100.0 + 0.3)).sin())
            .collect();
        let w = activity_window(&shifted, 0.5).unwrap();
        assert_eq!(w.active.len(), 1);
        assert!(w.active[0].0 > w.active[0].1, "{:?}", w.active);
        assert!(w.is_active_at(99.0) && w.is_active_at(5.0) && !w.is_active_at(50.0));
    }

    /// Ralston at 1.3 m/s = 78 m/min: 29 + 0.0053·78² = 61.2452 cal/kg/min = 4.2709 W/kg.
    #[test]
    fn ralston_regression() {
        let e = crate::energy::ralston_cal_per_kg_min(78.0);
        assert!((e - 61.2452).abs() < 1e-9);
        assert!((crate::energy::ralston_w_per_kg(1.3) - 61.2452 * 4.184 / 60.0).abs() < 1e-12);
    }
}
