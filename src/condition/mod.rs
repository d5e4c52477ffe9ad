//! Signal conditioning: one analysis clock for every channel, short marker gaps filled, a
//! zero-lag low-pass, velocities and accelerations.
//!
//! [`condition`] runs, per channel and per contiguous run of valid samples:
//!
//! 1. **Validate** (fewer than 2 samples, non-finite or non-increasing times, infinite
//!    values, non-finite plate or pose values → [`crate::Error`] naming topic and time).
//! 2. **Fill marker gaps** up to [`ConditionOptions::max_gap`] with a not-a-knot cubic spline
//!    through 4 valid samples each side ([`gaps`]); longer gaps and gaps at either end stay
//!    NaN and are reported in [`Conditioned::gaps`].
//! 3. **Regularise the native sampling**: a channel whose sample times deviate from the
//!    uniform grid of its mean rate by more than 10⁻⁶ of an interval is first resampled onto
//!    that grid (the filter assumes uniform samples); a warning is given when intervals differ
//!    from the mean by more than 25 %.
//! 4. **Low-pass at the native rate** ([`butterworth`]): 2nd-order Butterworth forward and
//!    backward, cutoff corrected for the double pass, odd-reflection padding. Filtering before
//!    resampling anti-aliases fast channels (1 kHz plates) before decimation. Runs shorter
//!    than the filter's settling length are left unfiltered, with a warning.
//! 5. **Resample onto the analysis clock** ([`resample`]), by not-a-knot cubic spline (or
//!    linear); never beyond a run's span (those instants are NaN). When a channel's samples
//!    already sit on the clock (same rate and phase, to 10⁻⁶ of an interval) they are copied.
//! 6. **Differentiate** on the clock by central differences ([`derivative`], `O(h²)`:
//!    error `h²/6 · f‴` for velocity, `h²/12 · f⁗` for acceleration; second-order one-sided
//!    formulas at run ends).
//! 7. **Poses** ([`poses`]): quaternion signs made continuous, components filtered and
//!    resampled then renormalised, `ω = 2 q̇ q*`, `α = vec(2 q̈ q*)`; origins like markers.
//!
//! **The analysis clock.** `t_k = t_start + k / rate`, `rate` = [`ConditionOptions::rate`] or
//! the marker rate (1 / median sample interval), else the first plate's, else the poses'.
//! The clock's phase follows the first sample of the channel that sets the default rate
//! (markers, else poses, else plates), so at the default rate markers are copied, not
//! interpolated. It spans the interval where *all* channels present (markers, every plate,
//! poses) have samples: `t_start` is the first clock instant at or after the latest first
//! sample, and the clock ends at or before the earliest last sample. A marker missing at a
//! clock instant is NaN there; plates and poses are defined at every clock instant.
//!
//! **Cutoffs.** The defaults use the same cutoff (6 Hz) for markers, plates and poses: joint
//! moments combine kinematics and kinetics, and filtering them at different cutoffs creates
//! artefacts at impacts (Bisseling & Hof 2006, *J. Biomech.* 39:2438; Kristianslund,
//! Krosshaug & van den Bogert 2012, *J. Biomech.* 45:666).

pub mod butterworth;
pub mod derivative;
pub mod gaps;
pub mod poses;
pub mod resample;
pub mod spline;

use std::path::PathBuf;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::recording::Recording;
use crate::{Error, Result, Warning};
use butterworth::ZeroLagLowPass;
pub use resample::Interpolation;

/// Options of [`condition`]. Rates in Hz, durations in s.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConditionOptions {
    /// Analysis rate, Hz; `None` = the marker rate (1 / median sample interval), else the first
    /// plate's, else the poses'.
    pub rate: Option<f64>,
    /// Low-pass cutoff of the marker positions (−3 dB of the double pass), Hz. Default 6.
    pub marker_cutoff: f64,
    /// Cutoff of the plate wrenches, Hz; `None` = `marker_cutoff`, because the same cutoff for
    /// kinematics and kinetics avoids impact artefacts in joint moments (Bisseling & Hof 2006;
    /// Kristianslund et al. 2012).
    pub plate_cutoff: Option<f64>,
    /// Cutoff of the pose origins and quaternions, Hz; `None` = `marker_cutoff`.
    pub pose_cutoff: Option<f64>,
    /// Longest marker gap filled, s (the unobserved interval between the valid samples either
    /// side). Default 0.1. Longer gaps stay missing and are reported.
    pub max_gap: f64,
    /// Gap filling and resampling method. Default cubic.
    pub interpolation: Interpolation,
    /// Low-pass filter the channels (default true); false for noise-free synthetic data.
    pub filter: bool,
}

impl Default for ConditionOptions {
    fn default() -> Self {
        ConditionOptions {
            rate: None,
            marker_cutoff: 6.0,
            plate_cutoff: None,
            pose_cutoff: None,
            max_gap: 0.1,
            interpolation: Interpolation::Cubic,
            filter: true,
        }
    }
}

impl ConditionOptions {
    /// The plate cutoff in effect, Hz.
    pub fn effective_plate_cutoff(&self) -> f64 {
        self.plate_cutoff.unwrap_or(self.marker_cutoff)
    }
    /// The pose cutoff in effect, Hz.
    pub fn effective_pose_cutoff(&self) -> f64 {
        self.pose_cutoff.unwrap_or(self.marker_cutoff)
    }
}

/// Every channel of a recording on one analysis clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditioned {
    /// The analysis clock, s since the recording's `t0_ns`: `t_k = t_start + k / rate`.
    pub times: Vec<f64>,
    /// Analysis rate, Hz.
    pub rate: f64,
    /// Conditioned markers, if the recording has markers.
    pub markers: Option<ConditionedMarkers>,
    /// Conditioned plate wrenches, one per plate track.
    pub plates: Vec<ConditionedPlate>,
    /// Conditioned poses, if the recording has poses.
    pub poses: Option<ConditionedPoses>,
    /// Every marker gap, filled or not.
    pub gaps: Vec<GapReport>,
    /// What conditioning noticed (irregular sampling, short runs, high cutoffs, long gaps).
    pub warnings: Vec<Warning>,
}

/// Marker kinematics on the clock, lab frame, frame-major (`[frame * names.len() + marker]`),
/// NaN where the marker is still missing.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionedMarkers {
    /// The topic the markers came from.
    pub topic: String,
    /// Marker names, in the recording's order.
    pub names: Vec<String>,
    /// Position, m.
    pub position: Vec<Vector3<f64>>,
    /// Velocity, m/s.
    pub velocity: Vec<Vector3<f64>>,
    /// Acceleration, m/s².
    pub acceleration: Vec<Vector3<f64>>,
    /// Whether the clock instant lies inside a filled gap (its value is interpolated).
    pub filled: Vec<bool>,
}

/// One plate's wrench on the clock, at the plate origin, in the plate frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionedPlate {
    /// The topic the samples came from.
    pub topic: String,
    /// Plate id.
    pub plate: String,
    /// Ground reaction force, N.
    pub force: Vec<Vector3<f64>>,
    /// Moment about the plate origin, N·m.
    pub moment: Vec<Vector3<f64>>,
}

/// Segment poses on the clock, frame-major (`[frame * segments.len() + segment]`), lab frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionedPoses {
    /// The topic the poses came from.
    pub topic: String,
    /// Segment names.
    pub segments: Vec<String>,
    /// Segment origin, m.
    pub origin: Vec<Vector3<f64>>,
    /// Origin velocity, m/s.
    pub origin_velocity: Vec<Vector3<f64>>,
    /// Origin acceleration, m/s².
    pub origin_acceleration: Vec<Vector3<f64>>,
    /// Rotation from the segment frame to the lab.
    pub rotation: Vec<UnitQuaternion<f64>>,
    /// Angular velocity ω, lab frame, rad/s.
    pub angular_velocity: Vec<Vector3<f64>>,
    /// Angular acceleration α = dω/dt, lab frame, rad/s².
    pub angular_acceleration: Vec<Vector3<f64>>,
}

/// One marker gap (a maximal run of missing samples at the marker's native rate).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GapReport {
    /// Marker name.
    pub marker: String,
    /// Time of the first missing sample, s.
    pub start: f64,
    /// Time of the last missing sample, s.
    pub end: f64,
    /// Whether it was filled (interior and no longer than `max_gap`).
    pub filled: bool,
}

/// Slack, in sample intervals, for "same instant" comparisons that absorb clock rounding.
const TIME_SLACK: f64 = 1e-6;
/// Relative deviation from a uniform grid below which a channel is treated as uniform.
const UNIFORM_TOL: f64 = 1e-6;
/// Most analysis-clock instants accepted (a guard against absurd rates).
const MAX_CLOCK: usize = 200_000_000;
/// Relative interval deviation above which irregular sampling is warned about.
const JITTER_WARN: f64 = 0.25;

/// The analysis clock.
struct Clock {
    times: Vec<f64>,
    rate: f64,
}

/// How a channel's native samples relate to the uniform grid and the clock.
struct Native<'a> {
    topic: &'a str,
    times: &'a [f64],
    /// Mean rate, Hz (the filter's rate).
    rate: f64,
    /// The uniform grid at the mean rate, when the samples are irregular.
    grid: Option<Vec<f64>>,
    /// `Some(off)` when native sample `i` sits on clock instant `i − off`.
    clock_offset: Option<usize>,
}

fn path(rec: &Recording) -> PathBuf {
    PathBuf::from(&rec.source)
}

/// Check a channel's times: at least 2, finite, strictly increasing.
fn check_times(rec: &Recording, topic: &str, times: &[f64]) -> Result<()> {
    if times.len() < 2 {
        return Err(Error::EmptyRecording {
            path: path(rec),
            what: format!(
                "topic {topic} has {} sample(s); at least 2 are needed to condition a channel",
                times.len()
            ),
        });
    }
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::BadTimestamps {
                path: path(rec),
                topic: topic.into(),
                time_s: if i > 0 { times[i - 1] } else { f64::NAN },
                what: format!("non-finite time {t} at sample {i}"),
            });
        }
        if i > 0 && t <= times[i - 1] {
            return Err(Error::BadTimestamps {
                path: path(rec),
                topic: topic.into(),
                time_s: t,
                what: format!("time {t} s follows {} s (sample {i})", times[i - 1]),
            });
        }
    }
    Ok(())
}

/// The channel's sample rate: 1 / median sample interval — or, when every interval lies
/// within 1 % of the median (a regularly sampled channel), the mean rate over the whole span,
/// which nanosecond log times carry to ~10⁻⁹ where single intervals jitter by a nanosecond
/// (60 Hz → 16 666 667 or 16 666 666 ns). Snapped to a whole number of Hz within 10⁻⁹.
fn median_rate(times: &[f64]) -> f64 {
    let mut d: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    let regular = d.iter().all(|&x| (x - m).abs() <= 0.01 * m);
    let r = if regular {
        (times.len() - 1) as f64 / (times[times.len() - 1] - times[0])
    } else {
        1.0 / m
    };
    if (r.round() - r).abs() <= 1e-9 * r {
        r.round()
    } else {
        r
    }
}

fn check_option(ok: bool, what: String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::BadOption(what))
    }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

impl<'a> Native<'a> {
    fn new(topic: &'a str, times: &'a [f64], clock: &Clock, warnings: &mut Vec<Warning>) -> Self {
        let n = times.len();
        let t0 = times[0];
        let dt = (times[n - 1] - t0) / (n - 1) as f64;
        let dev = times
            .iter()
            .enumerate()
            .map(|(i, &t)| (t - (t0 + i as f64 * dt)).abs())
            .fold(0.0, f64::max)
            / dt;
        let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
        for w in times.windows(2) {
            dmin = dmin.min(w[1] - w[0]);
            dmax = dmax.max(w[1] - w[0]);
        }
        if (dmax / dt - 1.0).max(1.0 - dmin / dt) > JITTER_WARN {
            warnings.push(Warning {
                topic: Some(topic.into()),
                time_s: Some(t0),
                message: format!(
                    "irregular sampling: intervals from {:.3} ms to {:.3} ms around a mean of \
                     {:.3} ms; resampled to the mean rate {:.3} Hz before filtering (check the \
                     recorder's clock or dropped messages)",
                    dmin * 1e3,
                    dmax * 1e3,
                    dt * 1e3,
                    1.0 / dt
                ),
            });
        }
        let grid = (dev > UNIFORM_TOL).then(|| (0..n).map(|i| t0 + i as f64 * dt).collect());
        let clock_offset = if grid.is_none() {
            let h = 1.0 / clock.rate;
            let off = ((clock.times[0] - t0) / h).round();
            let ok = off >= 0.0
                && ((dt - h) / h).abs() <= TIME_SLACK
                && times.iter().enumerate().all(|(i, &t)| {
                    (t - (clock.times[0] + (i as f64 - off) * h)).abs() <= TIME_SLACK * h
                });
            ok.then_some(off as usize)
        } else {
            None
        };
        Native {
            topic,
            times,
            rate: 1.0 / dt,
            grid,
            clock_offset,
        }
    }
}

/// Reused buffers.
#[derive(Default)]
struct Work {
    buf: Vec<Vec<f64>>,
    scratch: Vec<f64>,
}

/// Condition the valid runs of the native columns `cols` (NaN = missing, shared by all
/// columns) onto the clock, into `out` (clock-length columns, prefilled with NaN).
#[allow(clippy::too_many_arguments)]
fn condition_columns(
    native: &Native,
    cols: &[Vec<f64>],
    filter: Option<&ZeroLagLowPass>,
    clock: &Clock,
    method: Interpolation,
    out: &mut [Vec<f64>],
    work: &mut Work,
    label: &str,
    warnings: &mut Vec<Warning>,
) -> Result<()> {
    let n = native.times.len();
    let d = cols.len();
    work.buf.resize_with(d, Vec::new);
    let nclock = clock.times.len();
    let mut i = 0;
    while i < n {
        if !cols[0][i].is_finite() {
            i += 1;
            continue;
        }
        let s = i;
        while i < n && cols[0][i].is_finite() {
            i += 1;
        }
        let e = i;
        let run_times = &native.times[s..e];
        // The run's samples on a uniform grid: as they are, or resampled onto the mean grid.
        let grid_times: &[f64] = match &native.grid {
            None => run_times,
            Some(g) => {
                let slack = TIME_SLACK / native.rate;
                let r = resample::range_within(g, run_times[0], run_times[e - s - 1], slack);
                &g[r]
            }
        };
        let m = grid_times.len();
        if m < 2 || e - s < 2 {
            warnings.push(Warning {
                topic: Some(native.topic.into()),
                time_s: Some(run_times[0]),
                message: format!(
                    "{label}: an isolated sample between gaps cannot be conditioned; dropped"
                ),
            });
            continue;
        }
        for (c, col) in cols.iter().enumerate() {
            let b = &mut work.buf[c];
            b.clear();
            if native.grid.is_some() {
                b.resize(m, 0.0);
                resample::resample(run_times, &col[s..e], grid_times, method, b)?;
            } else {
                b.extend_from_slice(&col[s..e]);
            }
        }
        if let Some(f) = filter {
            if m >= f.min_run() {
                for b in work.buf.iter_mut().take(d) {
                    f.apply(b, &mut work.scratch);
                }
            } else {
                warnings.push(Warning {
                    topic: Some(native.topic.into()),
                    time_s: Some(run_times[0]),
                    message: format!(
                        "{label}: a run of {m} samples ({:.3} s) is shorter than the {:.2} Hz \
                         low-pass's settling length of {} samples; left unfiltered",
                        run_times[e - s - 1] - run_times[0],
                        f.cutoff_hz,
                        f.min_run()
                    ),
                });
            }
        }
        match native.clock_offset {
            Some(off) => {
                // Samples already on the clock: copy.
                let k0 = s.saturating_sub(off).min(nclock);
                let k1 = e.saturating_sub(off).min(nclock);
                if k1 > k0 {
                    let (b0, b1) = (k0 + off - s, k1 + off - s);
                    for (c, o) in out.iter_mut().enumerate() {
                        o[k0..k1].copy_from_slice(&work.buf[c][b0..b1]);
                    }
                }
            }
            None => {
                let slack = TIME_SLACK / native.rate;
                let r =
                    resample::range_within(&clock.times, grid_times[0], grid_times[m - 1], slack);
                if r.is_empty() {
                    continue;
                }
                for (c, o) in out.iter_mut().enumerate() {
                    resample::resample(
                        grid_times,
                        &work.buf[c],
                        &clock.times[r.clone()],
                        method,
                        &mut o[r.clone()],
                    )?;
                }
            }
        }
    }
    Ok(())
}

/// Design the filter for a channel, or `None` when filtering is off.
fn design(
    opts: &ConditionOptions,
    cutoff: f64,
    native: &Native,
    kind: &str,
) -> Result<Option<ZeroLagLowPass>> {
    if !opts.filter {
        return Ok(None);
    }
    ZeroLagLowPass::new(cutoff, native.rate)
        .map(Some)
        .map_err(|e| Error::BadOption(format!("{kind} topic {}: {e}", native.topic)))
}

fn bad_value(rec: &Recording, topic: &str, field: String, t: f64, what: &str) -> Error {
    Error::BadValue {
        path: path(rec),
        topic: topic.into(),
        field,
        time_s: t,
        what: what.into(),
    }
}

/// Condition a recording: fill short marker gaps, low-pass, resample every channel onto one
/// analysis clock and differentiate (see the module docs for the method and its errors).
///
/// Errors: [`Error::BadOption`] for a non-positive rate, cutoff or `max_gap`, or a cutoff the
/// native rate cannot carry; [`Error::EmptyRecording`] for no channels, a channel with fewer
/// than 2 samples or channels that overlap for fewer than 4 clock instants;
/// [`Error::BadTimestamps`] for non-finite or non-increasing times; [`Error::BadValue`] for
/// infinite marker coordinates, non-finite plate or pose values, or array lengths that do not
/// match the times.
pub fn condition(rec: &Recording, opts: &ConditionOptions) -> Result<Conditioned> {
    if let Some(r) = opts.rate {
        check_option(
            positive(r),
            format!("analysis rate must be positive, not {r} Hz"),
        )?;
    }
    for (name, c) in [
        ("marker", opts.marker_cutoff),
        ("plate", opts.effective_plate_cutoff()),
        ("pose", opts.effective_pose_cutoff()),
    ] {
        check_option(
            positive(c),
            format!("{name} cutoff must be positive, not {c} Hz"),
        )?;
    }
    check_option(
        opts.max_gap.is_finite() && opts.max_gap >= 0.0,
        format!(
            "maximum gap must be zero or positive, not {} s",
            opts.max_gap
        ),
    )?;

    // Channels, in clock-reference order: markers, plates, poses.
    let mut channels: Vec<(&str, &[f64])> = Vec::new();
    if let Some(m) = &rec.markers {
        channels.push((&m.topic, &m.times));
    }
    // Kinematics set the default clock (markers, else poses), plates only when alone: the
    // analysis runs at the rate of the motion, and plates are filtered and decimated onto it.
    if let Some(p) = &rec.poses {
        channels.push((&p.topic, &p.times));
    }
    for p in &rec.plates {
        channels.push((&p.topic, &p.times));
    }
    let Some(&(_, ref_times)) = channels.first() else {
        return Err(Error::EmptyRecording {
            path: path(rec),
            what: "no marker, force-plate or pose channel to condition".into(),
        });
    };
    for (topic, times) in &channels {
        check_times(rec, topic, times)?;
    }
    check_lengths(rec)?;
    check_plausible(rec)?;

    let rate = opts.rate.unwrap_or_else(|| median_rate(ref_times));
    let t_lo = channels.iter().map(|c| c.1[0]).fold(f64::MIN, f64::max);
    let t_hi = channels
        .iter()
        .map(|c| c.1[c.1.len() - 1])
        .fold(f64::MAX, f64::min);
    let k0 = ((t_lo - ref_times[0]) * rate - TIME_SLACK).ceil();
    let t_start = ref_times[0] + k0 / rate;
    let span = (t_hi - t_start) * rate + TIME_SLACK;
    if span < 3.0 {
        let list: Vec<String> = channels
            .iter()
            .map(|(t, ts)| format!("{t} {:.6}–{:.6} s", ts[0], ts[ts.len() - 1]))
            .collect();
        return Err(Error::EmptyRecording {
            path: path(rec),
            what: format!(
                "the channels overlap for fewer than 4 analysis instants at {rate} Hz ({}); \
                 conditioning needs a common time span",
                list.join(", ")
            ),
        });
    }
    if span > MAX_CLOCK as f64 {
        return Err(Error::BadOption(format!(
            "an analysis rate of {rate} Hz over {:.3} s would make {span:.0} clock instants \
             (more than {MAX_CLOCK}); choose a lower rate",
            t_hi - t_start
        )));
    }
    let nclock = span.floor() as usize + 1;
    let clock = Clock {
        times: (0..nclock).map(|k| t_start + k as f64 / rate).collect(),
        rate,
    };
    let mut warnings = Vec::new();
    let nyq_warn = 0.25 * rate;
    for (name, c, present) in [
        ("marker", opts.marker_cutoff, rec.markers.is_some()),
        (
            "plate",
            opts.effective_plate_cutoff(),
            !rec.plates.is_empty(),
        ),
        ("pose", opts.effective_pose_cutoff(), rec.poses.is_some()),
    ] {
        if opts.filter && present && c >= nyq_warn {
            warnings.push(Warning {
                topic: None,
                time_s: None,
                message: format!(
                    "the {name} cutoff {c} Hz is at or above half the Nyquist frequency of the \
                     {rate} Hz analysis rate; derivatives will carry noise close to Nyquist — \
                     lower the cutoff or raise the rate"
                ),
            });
        }
    }

    let mut work = Work::default();
    let mut gaps_out = Vec::new();

    let markers = match &rec.markers {
        None => None,
        Some(mt) => Some(condition_markers(
            rec,
            mt,
            opts,
            &clock,
            &mut work,
            &mut gaps_out,
            &mut warnings,
        )?),
    };

    let mut plates = Vec::with_capacity(rec.plates.len());
    for p in &rec.plates {
        let native = Native::new(&p.topic, &p.times, &clock, &mut warnings);
        let n = p.times.len();
        let mut cols = vec![vec![0.0; n]; 6];
        #[allow(clippy::needless_range_loop)]
        for i in 0..n {
            for c in 0..3 {
                cols[c][i] = p.force[i][c];
                cols[c + 3][i] = p.moment[i][c];
            }
            if let Some(c) = (0..6).find(|&c| !cols[c][i].is_finite()) {
                let field = format!(
                    "{}.{}",
                    if c < 3 { "force" } else { "moment" },
                    ["x", "y", "z"][c % 3]
                );
                return Err(bad_value(
                    rec,
                    &p.topic,
                    field,
                    p.times[i],
                    "non-finite value; plate samples must be finite — drop or repair the sample",
                ));
            }
        }
        let filter = design(opts, opts.effective_plate_cutoff(), &native, "plate")?;
        let mut out = vec![vec![f64::NAN; nclock]; 6];
        let label = format!("plate {}", p.plate);
        condition_columns(
            &native,
            &cols,
            filter.as_ref(),
            &clock,
            opts.interpolation,
            &mut out,
            &mut work,
            &label,
            &mut warnings,
        )?;
        let v = |c: usize, k: usize| Vector3::new(out[c][k], out[c + 1][k], out[c + 2][k]);
        plates.push(ConditionedPlate {
            topic: p.topic.clone(),
            plate: p.plate.clone(),
            force: (0..nclock).map(|k| v(0, k)).collect(),
            moment: (0..nclock).map(|k| v(3, k)).collect(),
        });
    }

    let poses = match &rec.poses {
        None => None,
        Some(pt) => Some(condition_poses(
            rec,
            pt,
            opts,
            &clock,
            &mut work,
            &mut warnings,
        )?),
    };

    Ok(Conditioned {
        times: clock.times,
        rate,
        markers,
        plates,
        poses,
        gaps: gaps_out,
        warnings,
    })
}

/// Array lengths must match the times.
fn check_lengths(rec: &Recording) -> Result<()> {
    let mismatch = |topic: &str, field: &str, got: usize, want: usize| Error::BadValue {
        path: path(rec),
        topic: topic.into(),
        field: field.into(),
        time_s: f64::NAN,
        what: format!("{got} values for {want} expected (samples × entities)"),
    };
    if let Some(m) = &rec.markers {
        let want = m.times.len() * m.names.len();
        if m.positions.len() != want {
            return Err(mismatch(&m.topic, "positions", m.positions.len(), want));
        }
    }
    for p in &rec.plates {
        if p.force.len() != p.times.len() {
            return Err(mismatch(&p.topic, "force", p.force.len(), p.times.len()));
        }
        if p.moment.len() != p.times.len() {
            return Err(mismatch(&p.topic, "moment", p.moment.len(), p.times.len()));
        }
    }
    if let Some(p) = &rec.poses {
        let want = p.times.len() * p.segments.len();
        if p.origins.len() != want {
            return Err(mismatch(&p.topic, "origins", p.origins.len(), want));
        }
        if p.rotations.len() != want {
            return Err(mismatch(&p.topic, "rotations", p.rotations.len(), want));
        }
    }
    Ok(())
}

/// Farther than this from the lab origin a marker or segment position is a glitch or a unit
/// error, not a measurement (a lab, even a long walkway, spans tens of metres).
pub const MAX_POSITION_M: f64 = 1_000.0;
/// More than this on a force plate is an overloaded or mis-scaled plate: drop landings reach
/// about 10 body weights (≈ 8 kN), and plates saturate near 10–20 kN.
pub const MAX_PLATE_FORCE_N: f64 = 20_000.0;

/// The first axis of `v` whose finite value exceeds `limit` in magnitude (non-finite values
/// are reported by the checks that name them as such).
fn implausible_axis(v: &Vector3<f64>, limit: f64) -> Option<&'static str> {
    ["x", "y", "z"]
        .into_iter()
        .zip(v.iter())
        .find(|(_, c)| c.is_finite() && c.abs() > limit)
        .map(|(a, _)| a)
}

/// Values that are finite but physically impossible stop the job, naming the field and the
/// time: filtering would smear them over their neighbours and every load downstream.
fn check_plausible(rec: &Recording) -> Result<()> {
    if let Some(m) = &rec.markers {
        let n = m.names.len().max(1);
        if let Some((k, p, axis)) = m
            .positions
            .iter()
            .enumerate()
            .find_map(|(k, p)| implausible_axis(p, MAX_POSITION_M).map(|axis| (k, p, axis)))
        {
            let (frame, marker) = (k / n, k % n);
            return Err(bad_value(
                rec,
                &m.topic,
                format!(
                    "{}.{axis}",
                    m.names.get(marker).map(String::as_str).unwrap_or("?")
                ),
                m.times.get(frame).copied().unwrap_or(f64::NAN),
                &format!(
                    "marker at ({:.6e}, {:.6e}, {:.6e}) m is more than {MAX_POSITION_M} m from the                      lab origin: a glitch or a unit error (bodyload reads metres); remove the                      sample (a missing marker is null) or fix the units",
                    p.x, p.y, p.z
                ),
            ));
        }
    }
    for pl in &rec.plates {
        if let Some((k, f)) = pl
            .force
            .iter()
            .enumerate()
            .find(|(_, f)| f.norm().is_finite() && f.norm() > MAX_PLATE_FORCE_N)
        {
            return Err(bad_value(
                rec,
                &pl.topic,
                format!("{}.force", pl.plate),
                pl.times.get(k).copied().unwrap_or(f64::NAN),
                &format!(
                    "force of {:.0} N exceeds {MAX_PLATE_FORCE_N} N: an overloaded or mis-scaled                      plate (check its calibration and units, N); cut the recording before this                      time or fix the plate's scale",
                    f.norm()
                ),
            ));
        }
    }
    if let Some(p) = &rec.poses {
        let n = p.segments.len().max(1);
        if let Some((k, axis)) = p
            .origins
            .iter()
            .enumerate()
            .find_map(|(k, o)| implausible_axis(o, MAX_POSITION_M).map(|axis| (k, axis)))
        {
            return Err(bad_value(
                rec,
                &p.topic,
                format!(
                    "{}.origin.{axis}",
                    p.segments.get(k % n).map(String::as_str).unwrap_or("?")
                ),
                p.times.get(k / n).copied().unwrap_or(f64::NAN),
                &format!(
                    "segment origin more than {MAX_POSITION_M} m from the lab origin: a glitch                      or a unit error (bodyload reads metres)"
                ),
            ));
        }
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn condition_markers(
    rec: &Recording,
    mt: &crate::recording::MarkerTrack,
    opts: &ConditionOptions,
    clock: &Clock,
    work: &mut Work,
    gaps_out: &mut Vec<GapReport>,
    warnings: &mut Vec<Warning>,
) -> Result<ConditionedMarkers> {
    let native = Native::new(&mt.topic, &mt.times, clock, warnings);
    let filter = design(opts, opts.marker_cutoff, &native, "marker")?;
    let (n, nm, nclock) = (mt.times.len(), mt.names.len(), clock.times.len());
    let h = 1.0 / clock.rate;
    let nan3 = Vector3::repeat(f64::NAN);
    let mut position = vec![nan3; nclock * nm];
    let mut velocity = vec![nan3; nclock * nm];
    let mut acceleration = vec![nan3; nclock * nm];
    let mut filled = vec![false; nclock * nm];
    // Markers are processed in blocks: the frame-major input and outputs are gathered and
    // scattered a block at a time (contiguous runs of a frame), not with one strided pass
    // per marker, which would miss the cache on every frame.
    let block = MARKER_BLOCK.min(nm.max(1));
    let mut cols = vec![vec![0.0; n]; 3 * block];
    let mut out = vec![vec![f64::NAN; nclock]; 3 * block];
    let mut vel = vec![vec![0.0; nclock]; 3 * block];
    let mut acc = vec![vec![0.0; nclock]; 3 * block];
    let mut valid = vec![false; n];
    let (mut knots, mut vals) = (Vec::new(), Vec::new());
    for b0 in (0..nm).step_by(block) {
        let nb = block.min(nm - b0);
        #[allow(clippy::needless_range_loop)]
        for i in 0..n {
            let row = &mt.positions[i * nm + b0..i * nm + b0 + nb];
            for (j, p) in row.iter().enumerate() {
                if let Some(c) = (0..3).find(|&c| p[c].is_infinite()) {
                    return Err(bad_value(
                        rec,
                        &mt.topic,
                        format!("{}.{}", mt.names[b0 + j], ["x", "y", "z"][c]),
                        mt.times[i],
                        "infinite coordinate; a missing marker must be NaN (or absent), not \
                         infinite",
                    ));
                }
                let ok = p.iter().all(|c| c.is_finite());
                for c in 0..3 {
                    cols[3 * j + c][i] = if ok { p[c] } else { f64::NAN };
                }
            }
        }
        for j in 0..nb {
            let mi = b0 + j;
            let name = &mt.names[mi];
            let cols = &mut cols[3 * j..3 * j + 3];
            let out = &mut out[3 * j..3 * j + 3];
            for (v, x) in valid.iter_mut().zip(&cols[0]) {
                *v = x.is_finite();
            }
            marker_gaps(
                mt,
                mi,
                opts,
                clock,
                &valid,
                cols,
                &mut filled,
                gaps_out,
                warnings,
                &mut knots,
                &mut vals,
            )?;
            for o in out.iter_mut() {
                o.fill(f64::NAN);
            }
            condition_columns(
                &native,
                cols,
                filter.as_ref(),
                clock,
                opts.interpolation,
                out,
                work,
                &format!("marker {name}"),
                warnings,
            )?;
            for c in 0..3 {
                derivative::derivatives(&out[c], h, &mut vel[3 * j + c], &mut acc[3 * j + c]);
            }
        }
        let col3 = |v: &[Vec<f64>], j: usize, k: usize| {
            Vector3::new(v[3 * j][k], v[3 * j + 1][k], v[3 * j + 2][k])
        };
        for k in 0..nclock {
            for j in 0..nb {
                let idx = k * nm + b0 + j;
                position[idx] = col3(&out, j, k);
                velocity[idx] = col3(&vel, j, k);
                acceleration[idx] = col3(&acc, j, k);
            }
        }
    }
    Ok(ConditionedMarkers {
        topic: mt.topic.clone(),
        names: mt.names.clone(),
        position,
        velocity,
        acceleration,
        filled,
    })
}

fn condition_poses(
    rec: &Recording,
    pt: &crate::recording::PoseTrack,
    opts: &ConditionOptions,
    clock: &Clock,
    work: &mut Work,
    warnings: &mut Vec<Warning>,
) -> Result<ConditionedPoses> {
    let native = Native::new(&pt.topic, &pt.times, clock, warnings);
    let filter = design(opts, opts.effective_pose_cutoff(), &native, "pose")?;
    let (n, ns, nclock) = (pt.times.len(), pt.segments.len(), clock.times.len());
    let h = 1.0 / clock.rate;
    let zero = Vector3::zeros();
    let mut origin = vec![zero; nclock * ns];
    let mut origin_velocity = vec![zero; nclock * ns];
    let mut origin_acceleration = vec![zero; nclock * ns];
    let mut rotation = vec![UnitQuaternion::identity(); nclock * ns];
    let mut angular_velocity = vec![zero; nclock * ns];
    let mut angular_acceleration = vec![zero; nclock * ns];
    let mut cols = vec![vec![0.0; n]; 7];
    let mut out = vec![vec![f64::NAN; nclock]; 7];
    let mut q = vec![[0.0; 4]; n];
    let mut qc = vec![[0.0; 4]; nclock];
    let (mut vel, mut acc) = (vec![0.0; nclock], vec![0.0; nclock]);
    let (mut om, mut al) = (vec![zero; nclock], vec![zero; nclock]);
    for (si, name) in pt.segments.iter().enumerate() {
        for i in 0..n {
            let o = pt.origins[i * ns + si];
            let r = pt.rotations[i * ns + si].into_inner();
            q[i] = [r.w, r.i, r.j, r.k];
            let bad = (0..3)
                .find(|&c| !o[c].is_finite())
                .map(|c| format!("{name}.origin.{}", ["x", "y", "z"][c]))
                .or_else(|| {
                    (0..4)
                        .find(|&c| !q[i][c].is_finite())
                        .map(|c| format!("{name}.rotation.{}", ["w", "x", "y", "z"][c]))
                });
            if let Some(field) = bad {
                return Err(bad_value(
                    rec,
                    &pt.topic,
                    field,
                    pt.times[i],
                    "non-finite pose value; poses must be finite",
                ));
            }
            for c in 0..3 {
                cols[c][i] = o[c];
            }
        }
        poses::make_continuous(&mut q);
        for i in 0..n {
            for c in 0..4 {
                cols[3 + c][i] = q[i][c];
            }
        }
        for o in out.iter_mut() {
            o.fill(f64::NAN);
        }
        condition_columns(
            &native,
            &cols,
            filter.as_ref(),
            clock,
            opts.interpolation,
            &mut out,
            work,
            &format!("segment {name}"),
            warnings,
        )?;
        for c in 0..3 {
            derivative::derivatives(&out[c], h, &mut vel, &mut acc);
            for k in 0..nclock {
                let idx = k * ns + si;
                origin[idx][c] = out[c][k];
                origin_velocity[idx][c] = vel[k];
                origin_acceleration[idx][c] = acc[k];
            }
        }
        for (k, qk) in qc.iter_mut().enumerate() {
            let v = [out[3][k], out[4][k], out[5][k], out[6][k]];
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            *qk = v.map(|x| x / norm);
        }
        poses::angular_kinematics(&qc, h, &mut om, &mut al);
        for k in 0..nclock {
            let idx = k * ns + si;
            let [w, x, y, z] = qc[k];
            rotation[idx] = UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z));
            angular_velocity[idx] = om[k];
            angular_acceleration[idx] = al[k];
        }
    }
    Ok(ConditionedPoses {
        topic: pt.topic.clone(),
        segments: pt.segments.clone(),
        origin,
        origin_velocity,
        origin_acceleration,
        rotation,
        angular_velocity,
        angular_acceleration,
    })
}

/// Markers gathered and scattered per block of this many (see `condition_markers`).
const MARKER_BLOCK: usize = 8;

/// Find marker `mi`'s gaps, fill the short interior ones in `cols`, flag the filled clock
/// instants and report every gap.
#[allow(clippy::too_many_arguments)]
fn marker_gaps(
    mt: &crate::recording::MarkerTrack,
    mi: usize,
    opts: &ConditionOptions,
    clock: &Clock,
    valid: &[bool],
    cols: &mut [Vec<f64>],
    filled: &mut [bool],
    gaps_out: &mut Vec<GapReport>,
    warnings: &mut Vec<Warning>,
    knots: &mut Vec<usize>,
    vals: &mut Vec<f64>,
) -> Result<()> {
    let (n, nm) = (mt.times.len(), mt.names.len());
    let name = &mt.names[mi];
    let h = 1.0 / clock.rate;
    let gaps = gaps::find_gaps(valid);
    let (mut unfilled, mut unfilled_s) = (0usize, 0.0);
    for g in gaps {
        let len = g.length(&mt.times);
        let fill = len.is_some_and(|l| l <= opts.max_gap * (1.0 + 1e-9) + 1e-12);
        if fill {
            gaps::fill_gap(&mt.times, valid, g, opts.interpolation, cols, knots, vals)?;
            let (a, b) = (mt.times[g.first - 1], mt.times[g.last + 1]);
            let r = resample::range_within(&clock.times, a, b, -TIME_SLACK * h);
            for k in r {
                filled[k * nm + mi] = true;
            }
        } else {
            unfilled += 1;
            let a = if g.first > 0 {
                mt.times[g.first - 1]
            } else {
                mt.times[0]
            };
            let b = mt.times[(g.last + 1).min(n - 1)];
            unfilled_s += b - a;
        }
        gaps_out.push(GapReport {
            marker: name.clone(),
            start: mt.times[g.first],
            end: mt.times[g.last],
            filled: fill,
        });
    }
    if unfilled > 0 {
        warnings.push(Warning {
            topic: Some(mt.topic.clone()),
            time_s: None,
            message: format!(
                "marker {name}: {unfilled} gap(s) not filled (longer than {} s or at an end \
                     of the recording; {unfilled_s:.3} s in all); left missing",
                opts.max_gap
            ),
        });
    }
    Ok(())
}
