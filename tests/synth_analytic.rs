//! The analytic synthetic recording: determinism per seed, noise statistics, gaps, and
//! plate wrenches consistent with their analytic CoP.

use bodyload::dynamics::plate_load;
use bodyload::recording::Recording;
use bodyload::synth::{
    analytic_marker, analytic_plate, analytic_recording, gaps, SynthOptions, LONG_GAP,
    MARKER_NAMES, SHORT_GAP_MAX,
};

/// Every number of the recording as bits (NaN-safe equality).
fn fingerprint(r: &Recording) -> Vec<u64> {
    let mut v = Vec::new();
    let m = r.markers.as_ref().unwrap();
    v.extend(m.times.iter().map(|t| t.to_bits()));
    v.extend(
        m.positions
            .iter()
            .flat_map(|p| p.iter().map(|c| c.to_bits())),
    );
    for p in &r.plates {
        v.extend(p.times.iter().map(|t| t.to_bits()));
        v.extend(
            p.force
                .iter()
                .chain(&p.moment)
                .flat_map(|f| f.iter().map(|c| c.to_bits())),
        );
    }
    v
}

fn opts(seed: u64, noise: f64) -> SynthOptions {
    SynthOptions {
        duration: 4.0,
        rate: 100.0,
        seed,
        noise,
        gaps: true,
        plate_rate: 500.0,
    }
}

/// Same seed → bit-identical recording (markers, plates, metadata, geometry, subject);
/// another seed → different noise and different gap places.
#[test]
fn deterministic_for_a_seed() {
    let a = analytic_recording(&opts(7, 0.001)).unwrap();
    let b = analytic_recording(&opts(7, 0.001)).unwrap();
    let c = analytic_recording(&opts(8, 0.001)).unwrap();
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(a.metadata, b.metadata);
    assert_eq!(a.plate_geometry, b.plate_geometry);
    assert_eq!(a.subject, b.subject);
    assert_eq!(a.t0_ns, b.t0_ns);
    assert_ne!(fingerprint(&a), fingerprint(&c));
    // The noise itself differs (compare a frame no gap touches in either).
    let (ma, mc) = (a.markers.unwrap(), c.markers.unwrap());
    assert_ne!(ma.positions[0], mc.positions[0]);
    assert_ne!(gaps(&opts(7, 0.0)), gaps(&opts(8, 0.0)));
}

/// Without noise the samples are the analytic positions exactly; with σ = 2 mm the
/// deviations from the analytic positions have mean ≈ 0 and standard deviation ≈ σ
/// (48 000 values: tolerances 3 % of σ on the std, 0.05 mm on the mean, > 4 standard errors).
#[test]
fn noise_is_gaussian_with_sigma() {
    let clean = analytic_recording(&SynthOptions {
        gaps: false,
        ..opts(3, 0.0)
    })
    .unwrap();
    let m = clean.markers.unwrap();
    for (f, &t) in m.times.iter().enumerate().step_by(37) {
        for k in 0..m.n_markers() {
            assert_eq!(m.get(f, k).unwrap(), analytic_marker(k, t).0);
        }
    }
    let sigma = 0.002;
    let noisy = analytic_recording(&SynthOptions {
        gaps: false,
        ..opts(3, sigma)
    })
    .unwrap();
    let m = noisy.markers.unwrap();
    let mut d = Vec::new();
    for (f, &t) in m.times.iter().enumerate().take(1000) {
        for k in 0..m.n_markers() {
            let e = m.get(f, k).unwrap() - analytic_marker(k, t).0;
            d.extend(e.iter().copied());
        }
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 5e-5, "{mean}");
    assert!((sd / sigma - 1.0).abs() < 0.03, "{sd}");
}

/// The gaps are NaN exactly where `gaps` says: one long gap of 0.5 s (beyond the 0.1 s fill
/// limit) and three short ones whose span between present samples is ≤ 0.09 s, on distinct
/// markers, away from the ends; nothing else is missing.
#[test]
fn gaps_are_where_and_as_long_as_stated() {
    let o = opts(11, 0.0);
    let r = analytic_recording(&o).unwrap();
    let m = r.markers.unwrap();
    let g = gaps(&o);
    assert_eq!(g.len(), 4);
    assert_eq!(g[0].len as f64 / o.rate, LONG_GAP);
    for s in &g[1..] {
        assert!((s.len + 1) as f64 / o.rate <= SHORT_GAP_MAX + 1e-12 && s.len >= 1);
    }
    let mut markers: Vec<usize> = g.iter().map(|x| x.marker).collect();
    markers.sort();
    markers.dedup();
    assert_eq!(markers.len(), 4);
    let mut missing = 0;
    for f in 0..m.n_frames() {
        for k in 0..MARKER_NAMES.len() {
            let in_gap = g
                .iter()
                .any(|x| x.marker == k && f >= x.start && f < x.start + x.len);
            assert_eq!(m.get(f, k).is_none(), in_gap, "frame {f} marker {k}");
            missing += in_gap as usize;
        }
    }
    assert_eq!(missing, g.iter().map(|x| x.len).sum::<usize>());
    assert!(g
        .iter()
        .all(|x| x.start >= 50 && x.start + x.len <= m.n_frames() - 50));
}

/// The recorded plate samples (plate frame, moment about the origin) give back, through the
/// dynamics' CoP computation, the analytic lab force, CoP and free moment (tolerance 1e-9);
/// the recording carries the subject and both plates' geometry.
#[test]
fn plates_carry_the_analytic_wrench() {
    let o = opts(1, 0.0);
    let r = analytic_recording(&o).unwrap();
    assert_eq!(r.plates.len(), 2);
    assert_eq!(r.plate_geometry.len(), 2);
    assert!(r.subject.is_some());
    for (j, p) in r.plates.iter().enumerate() {
        assert_eq!(p.times.len(), o.samples(o.plate_rate));
        let geom = r
            .plate_geometry
            .iter()
            .find(|g| g.plate == p.plate)
            .unwrap();
        for i in (0..p.times.len()).step_by(97) {
            let truth = analytic_plate(j, p.times[i]);
            let load = plate_load(j, geom, &p.force[i], &p.moment[i], 20.0)
                .unwrap()
                .unwrap();
            assert!((load.force - truth.force).norm() < 1e-9);
            assert!((load.cop - truth.cop).norm() < 1e-9);
            assert!((load.free_moment - truth.free_moment).abs() < 1e-9);
        }
    }
}

/// Bad options are errors that name the option.
#[test]
fn bad_options_are_errors() {
    let e = analytic_recording(&SynthOptions {
        rate: 0.0,
        ..opts(1, 0.0)
    })
    .unwrap_err();
    assert!(e.to_string().contains("rate"), "{e}");
    let e = analytic_recording(&SynthOptions {
        noise: -1.0,
        ..opts(1, 0.0)
    })
    .unwrap_err();
    assert!(e.to_string().contains("noise"), "{e}");
    let e = analytic_recording(&SynthOptions {
        duration: f64::NAN,
        ..opts(1, 0.0)
    })
    .unwrap_err();
    assert!(e.to_string().contains("duration"), "{e}");
}
