use super::*;

fn pose(x: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, 0.1, -0.2),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
    )
}

/// Runs a tracker, calling it every `dt` for `duration`, with the base at `base(t)` and the bone
/// fixed; returns (call time, sample) for every delivery.
fn run(
    params: TrackerParams,
    seed: u64,
    dt: f64,
    duration: f64,
    base: impl Fn(f64) -> Isometry3<f64>,
) -> Vec<(f64, TrackerSample)> {
    let mut tr = Tracker::new(params, seed).unwrap();
    let n = (duration / dt).round() as u64;
    let bone = pose(0.0);
    let mut out = vec![];
    for k in 0..=n {
        let t = k as f64 * dt;
        if let Some(s) = tr.step(t, &base(t), &bone) {
            out.push((t, s));
        }
    }
    out
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    (m, var.sqrt())
}

#[test]
fn rate_and_latency_of_delivered_samples() {
    let p = TrackerParams::default();
    let out = run(p.clone(), 1, 1e-3, 60.0, |_| pose(0.0));
    // Frames 0 … 1199 are delivered within 60 s (frame 1200 at 60 s is delivered after it).
    assert_eq!(out.len(), 1200);
    for (k, (_, s)) in out.iter().enumerate() {
        assert!((s.t_measured - k as f64 / 20.0).abs() < 1e-12);
    }
    let lat: Vec<f64> = out
        .iter()
        .map(|(_, s)| s.t_delivered - s.t_measured)
        .collect();
    let (m, sd) = mean_sd(&lat);
    assert!((m - p.latency_s).abs() < 0.3e-3, "mean latency {m}");
    assert!(
        (sd / p.latency_jitter_s - 1.0).abs() < 0.1,
        "latency sd {sd}"
    );
    // Delivered at the first call at or after the delivery time.
    for (t_call, s) in &out {
        assert!(*t_call + 1e-9 >= s.t_delivered && *t_call < s.t_delivered + 1e-3 + 1e-9);
    }
    // Without jitter, exactly 14.2 ms, delivered at the 15th call after the frame.
    let fixed = TrackerParams {
        latency_jitter_s: 0.0,
        ..TrackerParams::default()
    };
    for (t_call, s) in run(fixed, 2, 1e-3, 2.0, |_| pose(0.0)) {
        assert!((s.t_delivered - s.t_measured - 0.0142).abs() < 1e-12);
        assert!((t_call - s.t_measured - 0.015).abs() < 1e-9);
    }
}

#[test]
fn static_and_dynamic_noise_have_the_documented_sd() {
    // The white noise alone (the unit's bias is tested below).
    let p = TrackerParams {
        dropout_probability: 0.0,
        bias_rms_m: 0.0,
        ..TrackerParams::default()
    };
    // Static: calls at 100 Hz hit every frame time exactly.
    let truth = pose(0.0);
    let out = run(p.clone(), 3, 0.01, 1000.0, |_| truth);
    assert!(out.len() > 19_000);
    for i in 0..3 {
        let e: Vec<f64> = out
            .iter()
            .map(|(_, s)| s.base.unwrap().translation.vector[i] - truth.translation.vector[i])
            .collect();
        let (m, sd) = mean_sd(&e);
        assert!(m.abs() < 3e-6, "axis {i} bias {m}");
        assert!((sd / p.noise_sd_m - 1.0).abs() < 0.1, "axis {i}: sd {sd}");
        let r: Vec<f64> = out
            .iter()
            .map(|(_, s)| (s.base.unwrap().rotation * truth.rotation.inverse()).scaled_axis()[i])
            .collect();
        let (_, sd_r) = mean_sd(&r);
        assert!(
            (sd_r / p.rotation_noise_sd_rad - 1.0).abs() < 0.1,
            "axis {i}: rot sd {sd_r}"
        );
    }
    // 3-D RMSE of the static noise is the 0.045 mm figure.
    let rmse = (out
        .iter()
        .map(|(_, s)| {
            (s.base.unwrap().translation.vector - truth.translation.vector).norm_squared()
        })
        .sum::<f64>()
        / out.len() as f64)
        .sqrt();
    assert!((rmse / 0.045e-3 - 1.0).abs() < 0.05, "RMSE {rmse}");
    // Dynamic: moving at the reference speed 0.2 m/s; the per-axis IQR is the 0.09 mm figure.
    let v = p.dynamic_reference_speed_m_s;
    let out = run(p.clone(), 4, 0.01, 1000.0, |t| pose(v * t));
    let mut e: Vec<f64> = out
        .iter()
        .skip(1)
        .map(|(_, s)| s.base.unwrap().translation.vector.y - 0.1)
        .collect();
    let (_, sd) = mean_sd(&e);
    assert!(
        (sd / p.dynamic_noise_sd_m - 1.0).abs() < 0.1,
        "dynamic sd {sd}"
    );
    e.sort_by(f64::total_cmp);
    let iqr = e[3 * e.len() / 4] - e[e.len() / 4];
    assert!((iqr / 0.09e-3 - 1.0).abs() < 0.1, "dynamic IQR {iqr}");
}

#[test]
fn dropouts_have_the_documented_fraction_and_come_in_bursts() {
    let p = TrackerParams::default();
    let out = run(p.clone(), 5, 0.05, 10_000.0, |_| pose(0.0));
    let n = out.len() as f64;
    let mut stats = vec![];
    for which in 0..2 {
        let valid: Vec<bool> = out
            .iter()
            .map(|(_, s)| {
                if which == 0 {
                    s.base.is_some()
                } else {
                    s.bone.is_some()
                }
            })
            .collect();
        let lost = valid.iter().filter(|v| !**v).count() as f64;
        let mut bursts = vec![];
        let mut run_len = 0;
        for v in &valid {
            if !v {
                run_len += 1;
            } else if run_len > 0 {
                bursts.push(run_len as f64);
                run_len = 0;
            }
        }
        let (mean_burst, _) = mean_sd(&bursts);
        stats.push((lost / n, mean_burst));
        assert!(
            (lost / n / p.dropout_probability - 1.0).abs() < 0.15,
            "marker {which}: dropout fraction {}",
            lost / n
        );
        assert!(
            (mean_burst / p.dropout_burst_mean - 1.0).abs() < 0.15,
            "marker {which}: mean burst {mean_burst}"
        );
    }
    // Base and bone are occluded independently.
    let both = out
        .iter()
        .filter(|(_, s)| s.base.is_none() && s.bone.is_none())
        .count() as f64;
    assert!(
        both / n < 5.0 * stats[0].0 * stats[1].0 + 1e-4,
        "both lost {}",
        both / n
    );
    assert!(both > 0.0);
}

#[test]
fn a_seed_reproduces_the_sample_sequence() {
    let go = |seed| {
        run(TrackerParams::default(), seed, 1e-3, 20.0, |t| {
            pose(0.002 * t)
        })
    };
    let (a, b, c) = (go(7), go(7), go(8));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn slow_callers_skip_frames_and_get_one_sample_per_call() {
    // Called at 10 Hz, a 20 Hz tracker takes one frame per call, stamped at the frame instant.
    let out = run(TrackerParams::default(), 6, 0.1, 5.0, |_| pose(0.0));
    assert!(out.len() >= 49);
    for w in out.windows(2) {
        assert!(w[1].1.t_measured > w[0].1.t_measured);
    }
}

#[test]
fn validation_names_the_field() {
    let cases = [
        (
            TrackerParams {
                rate_hz: 0.0,
                ..Default::default()
            },
            "rate_hz",
        ),
        (
            TrackerParams {
                rate_hz: -20.0,
                ..Default::default()
            },
            "rate_hz",
        ),
        (
            TrackerParams {
                latency_s: f64::NAN,
                ..Default::default()
            },
            "latency_s",
        ),
        (
            TrackerParams {
                latency_jitter_s: -1e-3,
                ..Default::default()
            },
            "latency_jitter_s",
        ),
        (
            TrackerParams {
                noise_sd_m: f64::INFINITY,
                ..Default::default()
            },
            "noise_sd_m",
        ),
        (
            TrackerParams {
                dynamic_noise_sd_m: 1e-6,
                ..Default::default()
            },
            "dynamic_noise_sd_m",
        ),
        (
            TrackerParams {
                dropout_probability: 1.0,
                ..Default::default()
            },
            "dropout_probability",
        ),
        (
            TrackerParams {
                dropout_burst_mean: 0.5,
                ..Default::default()
            },
            "dropout_burst_mean",
        ),
        (
            TrackerParams {
                dropout_probability: 0.7,
                dropout_burst_mean: 1.0,
                ..Default::default()
            },
            "dropout_probability",
        ),
        (
            TrackerParams {
                rotation_noise_sd_rad: -1.0,
                ..Default::default()
            },
            "rotation_noise_sd_rad",
        ),
    ];
    for (p, field) in cases {
        let e = Tracker::new(p, 0).unwrap_err();
        assert_eq!(e.0[0].key, format!("tracker.{field}"), "{e}");
    }
    let e = serde_json::from_str::<TrackerParams>(r#"{"rate": 20}"#).unwrap_err();
    assert!(e.to_string().contains("rate"), "{e}");
    let p: TrackerParams = serde_json::from_str(r#"{"rate_hz": 40}"#).unwrap();
    assert_eq!(p.latency_s, 0.0142);
}

#[test]
fn a_static_marker_is_measured_off_by_the_unit_s_bias_there() {
    let p = TrackerParams {
        dropout_probability: 0.0,
        rotation_noise_sd_rad: 0.0,
        ..TrackerParams::default()
    };
    let truth = pose(0.0);
    let out = run(p.clone(), 3, 0.01, 200.0, |_| truth);
    let want = p
        .bias_field()
        .marker_pose(&truth, &crate::sensors::bias::DEFAULT_FIDUCIALS_M);
    let bias = want.translation.vector - truth.translation.vector;
    assert!(
        bias.norm() > 1e-5,
        "the default unit has a bias here: {bias}"
    );
    for i in 0..3 {
        let e: Vec<f64> = out
            .iter()
            .map(|(_, s)| s.base.unwrap().translation.vector[i] - truth.translation.vector[i])
            .collect();
        let (m, _) = mean_sd(&e);
        // The mean error is the bias (the noise averages out over 4000 frames: sd 0.4 µm).
        assert!(
            (m - bias[i]).abs() < 2e-6,
            "axis {i}: mean {m}, bias {}",
            bias[i]
        );
    }
}

#[test]
fn a_registration_at_rest_reads_the_relative_pose_with_the_bias_and_averaged_noise() {
    let base = pose(0.05);
    let bone = pose(-0.1);
    let truth = bone.inverse() * base;
    // Without noise, bias or dropouts: the relative pose itself.
    let exact = TrackerParams {
        noise_sd_m: 0.0,
        dynamic_noise_sd_m: 0.0,
        rotation_noise_sd_rad: 0.0,
        dropout_probability: 0.0,
        bias_rms_m: 0.0,
        ..TrackerParams::default()
    };
    let r = Tracker::new(exact, 1)
        .unwrap()
        .register_at_rest(&base, &bone, 20)
        .unwrap();
    assert!((r.translation.vector - truth.translation.vector).norm() < 1e-12);
    assert!(r.rotation.angle_to(&truth.rotation) < 1e-12);
    // Noise alone: 20 frames average its sd down by √20 (two markers: √2 up), so over many
    // registrations the error's sd per axis is σ·√(2/20) ≈ 8.2 µm at the default 26 µm.
    let noisy = TrackerParams {
        bias_rms_m: 0.0,
        rotation_noise_sd_rad: 0.0,
        dropout_probability: 0.0,
        ..TrackerParams::default()
    };
    let sigma = noisy.noise_sd_m;
    let e: Vec<f64> = (0..400)
        .map(|seed| {
            let r = Tracker::new(noisy.clone(), seed)
                .unwrap()
                .register_at_rest(&base, &bone, 20)
                .unwrap();
            // In the bone marker's frame, its x axis.
            (r.translation.vector - truth.translation.vector)[0]
        })
        .collect();
    let (_, sd) = mean_sd(&e);
    let want = sigma * (2.0f64 / 20.0).sqrt();
    // The sd of 400 draws is within 10 % of the truth with odds of about 1 in 20 000.
    assert!((sd / want - 1.0).abs() < 0.15, "sd {sd} against {want}");
    // Every frame occluded: no registration. Half the frames in bursts of one is a marker
    // that enters occlusion at every clear frame, the first included.
    let blind = TrackerParams {
        dropout_probability: 0.5,
        dropout_burst_mean: 1.0,
        ..TrackerParams::default()
    };
    let r = Tracker::new(blind, 1)
        .unwrap()
        .register_at_rest(&base, &bone, 1);
    assert!(r.is_none(), "{r:?}");
}
