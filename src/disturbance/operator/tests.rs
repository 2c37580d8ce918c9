use super::*;

const DT: f64 = 1e-3;

fn quiet() -> OperatorParams {
    OperatorParams {
        drift_rms_m: [0.0; 3],
        tremor_rms_m: 0.0,
        ..OperatorParams::default()
    }
}

/// Unassisted closed loop with the robot locked and the handle rigidly following the target:
/// the operator sees the burr's (= target's) Y_s, Z_s deviation from the drawn line.
fn unassisted_run(params: &OperatorParams, seed: u64, duration: f64) -> Vec<Vector3<f64>> {
    let mut op = Operator::new(params.clone(), seed).unwrap();
    let n = (duration / DT).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    let mut seen = None;
    for k in 0..=n {
        let t = k as f64 * DT;
        let p = op.step(t, if k == 0 { 0.0 } else { DT }, seen);
        seen = Some(Vector3::new(0.0, p.y, p.z));
        out.push(p);
    }
    out
}

#[test]
fn same_seed_is_bit_identical_and_seeds_differ() {
    let p = OperatorParams::default();
    let a = unassisted_run(&p, 42, 10.0);
    let b = unassisted_run(&p, 42, 10.0);
    let c = unassisted_run(&p, 43, 10.0);
    assert!(a.iter().zip(&b).all(|(x, y)| x
        .iter()
        .zip(y.iter())
        .all(|(u, v)| u.to_bits() == v.to_bits())));
    let max_diff = a
        .iter()
        .zip(&c)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max);
    assert!(max_diff > 1e-4, "seeds 42 and 43 differ by only {max_diff}");
}

#[test]
fn voluntary_motion_covers_20_mm_in_10_s() {
    let mut op = Operator::new(OperatorParams::default(), 1).unwrap();
    let mut t = 0.0;
    op.step(0.0, 0.0, None);
    for k in 1..=10_000 {
        t = k as f64 * DT;
        op.step(t, DT, None);
    }
    assert!((t - 10.0).abs() < 1e-12);
    assert!((op.voluntary() - Vector3::new(0.020, 0.0, 0.0)).norm() < 1e-12);
    // The whole target, drift and tremor included, still advanced about 20 mm along X_s.
    assert!(
        (op.target().x - 0.020).abs() < 5e-3,
        "x = {}",
        op.target().x
    );
}

#[test]
fn correction_removes_a_constant_error_by_delayed_minimum_jerk_submovements() {
    let e0 = Vector3::new(0.0, 2.0e-3, -1.2e-3);
    let params = OperatorParams {
        start_offset_m: e0.into(),
        ..quiet()
    };
    let g = params.correction_gain;
    let (big_t, d) = (params.correction_interval_s, params.correction_duration_s);
    let thr = params.visual_threshold_m;
    let mut op = Operator::new(params, 3).unwrap();
    let mut seen = None;
    for k in 0..=5000 {
        let t = k as f64 * DT;
        let p = op.step(t, if k == 0 { 0.0 } else { DT }, seen);
        let dev = Vector3::new(0.0, p.y, p.z);
        seen = Some(dev);
        // Expected, per axis: at t_j = j·T a sub-movement removes g of the remaining error if
        // that error is above the dead zone; between sub-movements the error is (1 − g)^j e0.
        let mut expect = Vector3::zeros();
        for i in 1..3 {
            let mut err = e0[i];
            let mut pos = err;
            let mut j = 1;
            while j as f64 * big_t <= t + 1e-9 && err.abs() > thr {
                let (s, _) = min_jerk((t - j as f64 * big_t) / d);
                pos = err * (1.0 - g * s);
                err *= 1.0 - g;
                j += 1;
            }
            expect[i] = pos;
        }
        assert!(
            (dev - expect).norm() < 1e-8,
            "t = {t}: deviation {dev:?}, expected {expect:?}"
        );
        if t < big_t {
            assert_eq!(
                op.correction(),
                Vector3::zeros(),
                "nothing before the first decision"
            );
        }
    }
    // Final error is inside the dead zone, and the X_s component was never touched.
    let last = op.target();
    assert!(last.y.abs() <= thr && last.z.abs() <= thr, "{last:?}");
    assert_eq!(op.correction().x, 0.0);
    // The documented crossover of the defaults.
    let wc = OperatorParams::default().crossover_rad_s();
    assert!((2.0..=5.0).contains(&wc), "ω_c = {wc}");
}

#[test]
fn an_error_becomes_visible_only_after_the_visual_delay() {
    // An error appearing at 1.35 s is not seen by the decision at 1.5 s (which looks at 1.3 s),
    // only by the one at 2.0 s; the sub-movement is smooth (zero velocity at its start).
    let mut op = Operator::new(quiet(), 5).unwrap();
    let e = Vector3::new(0.0, 1.0e-3, 0.0);
    let mut first_move = None;
    for k in 0..=3000 {
        let t = k as f64 * DT;
        let seen = (t >= 1.35 - 1e-9).then_some(e);
        op.step(t, if k == 0 { 0.0 } else { DT }, seen);
        if first_move.is_none() && op.correction() != Vector3::zeros() {
            first_move = Some(t);
            // Only the voluntary 2 mm/s along X_s and a vanishing correction velocity.
            let v_corr = op.velocity() - Vector3::new(op.params().speed_m_s, 0.0, 0.0);
            assert!(v_corr.norm() < 1e-5, "starts smoothly: {v_corr:?}");
        }
    }
    let t0 = first_move.expect("a correction happened");
    assert!((t0 - 2.001).abs() < 1e-9, "first correction moved at {t0}");
}

#[test]
fn without_a_percept_the_target_is_voluntary_plus_drift_plus_tremor() {
    let params = OperatorParams {
        start_offset_m: [0.1e-3, -0.2e-3, 0.3e-3],
        ..OperatorParams::default()
    };
    let mut blind = Operator::new(params.clone(), 9).unwrap();
    let mut seeing = Operator::new(params, 9).unwrap();
    let mut seen = None;
    for k in 0..=10_000 {
        let t = k as f64 * DT;
        let dt = if k == 0 { 0.0 } else { DT };
        let p = blind.step(t, dt, None);
        let sum = blind.start_offset() + blind.voluntary() + blind.drift() + blind.tremor();
        assert_eq!(p, sum);
        assert_eq!(blind.correction(), Vector3::zeros());
        let q = seeing.step(t, dt, seen);
        seen = Some(Vector3::new(0.0, q.y, q.z));
        // The noise stream does not depend on what is seen.
        assert_eq!(blind.drift(), seeing.drift());
        assert_eq!(blind.tremor(), seeing.tremor());
    }
    assert!(seeing.correction().norm() > 0.0);
}

#[test]
fn drift_has_the_documented_rms_for_both_orders() {
    for order in [1, 2] {
        let params = OperatorParams {
            tremor_rms_m: 0.0,
            drift_order: order,
            ..OperatorParams::default()
        };
        let mut sum2 = Vector3::zeros();
        let mut n = 0usize;
        for seed in 0..20 {
            let mut op = Operator::new(params.clone(), seed).unwrap();
            for k in 0..=60_000 {
                let t = k as f64 * DT;
                op.step(t, if k == 0 { 0.0 } else { DT }, None);
                if t > 5.0 {
                    sum2 += op.drift().component_mul(&op.drift());
                    n += 1;
                }
            }
        }
        for i in 0..3 {
            let rms = (sum2[i] / n as f64).sqrt();
            let want = params.drift_rms_m[i];
            assert!(
                (rms / want - 1.0).abs() < 0.1,
                "order {order} axis {i}: rms {rms}, want {want}"
            );
        }
    }
}

#[test]
fn second_order_drift_stays_out_of_the_tremor_band_and_has_a_velocity() {
    let mut fractions = vec![];
    for order in [1, 2] {
        let params = OperatorParams {
            speed_m_s: 0.0,
            tremor_rms_m: 0.0,
            drift_order: order,
            ..OperatorParams::default()
        };
        let mut op = Operator::new(params, 21).unwrap();
        let mut y = vec![];
        let mut prev = Vector3::zeros();
        let mut prev_v = Vector3::zeros();
        let (mut err2, mut v2) = (0.0, 0.0);
        for k in 0..20_000 {
            let t = k as f64 * DT;
            op.step(t, if k == 0 { 0.0 } else { DT }, None);
            let v = op.velocity();
            if order == 2 && k > 0 {
                // The reported velocity matches the finite difference of the drift (to the
                // noise injected within one step).
                let fd = (op.drift() - prev) / DT;
                err2 += (fd - 0.5 * (v + prev_v)).norm_squared();
                v2 += v.norm_squared();
            }
            prev_v = v;
            prev = op.drift();
            if k >= 10_000 {
                y.push(op.drift().y);
            }
        }
        if order == 2 {
            let rel = (err2 / v2).sqrt();
            assert!(
                rel < 0.05,
                "velocity vs finite difference: relative RMS {rel}"
            );
        }
        let above = band_fraction(&y, 1.0 / DT, 6.0, 500.0);
        println!("drift order {order}: power fraction above 6 Hz {above:.2e}");
        fractions.push(above);
    }
    assert!(fractions[1] < 1e-4 && fractions[0] > 10.0 * fractions[1]);
}

/// Hann-windowed DFT power of `x` (sampled at `fs`) in bins whose frequency lies in [lo, hi],
/// as a fraction of the total windowed power (Parseval).
fn band_fraction(x: &[f64], fs: f64, lo: f64, hi: f64) -> f64 {
    let n = x.len();
    let w: Vec<f64> = (0..n)
        .map(|i| x[i] * (0.5 - 0.5 * (TAU * i as f64 / n as f64).cos()))
        .collect();
    let total: f64 = w.iter().map(|v| v * v).sum::<f64>();
    let df = fs / n as f64;
    let (k_lo, k_hi) = ((lo / df).ceil() as usize, (hi / df).floor() as usize);
    let mut band = 0.0;
    for k in k_lo..=k_hi {
        let (mut re, mut im) = (0.0, 0.0);
        let dphi = TAU * k as f64 / n as f64;
        for (i, v) in w.iter().enumerate() {
            let (s, c) = (dphi * i as f64).sin_cos();
            re += v * c;
            im -= v * s;
        }
        // One-sided: bins k and n − k.
        band += 2.0 * (re * re + im * im) / n as f64;
    }
    band / total
}

#[test]
fn tremor_is_band_limited_to_6_12_hz_with_the_target_rms() {
    let params = OperatorParams {
        speed_m_s: 0.0,
        drift_rms_m: [0.0; 3],
        ..OperatorParams::default()
    };
    let target = params.tremor_rms_m;
    let mut worst_fraction: f64 = 1.0;
    let mut worst_rms_err: f64 = 0.0;
    let mut within_10 = 0;
    let mut rms_all = vec![];
    for seed in 1..=10 {
        let mut op = Operator::new(params.clone(), seed).unwrap();
        let mut x = [vec![], vec![], vec![]];
        for k in 0..10_000 {
            let t = k as f64 * DT;
            op.step(t, if k == 0 { 0.0 } else { DT }, None);
            for (i, xi) in x.iter_mut().enumerate() {
                xi.push(op.tremor()[i]);
            }
        }
        for (i, xi) in x.iter().enumerate() {
            let rms = (xi.iter().map(|v| v * v).sum::<f64>() / xi.len() as f64).sqrt();
            let frac = band_fraction(xi, 1.0 / DT, 6.0, 12.0);
            println!(
                "seed {seed} axis {i}: tremor RMS {:.1} µm, 6–12 Hz power fraction {:.3}",
                rms * 1e6,
                frac
            );
            worst_fraction = worst_fraction.min(frac);
            rms_all.push(rms);
            worst_rms_err = worst_rms_err.max((rms / target - 1.0).abs());
            within_10 += usize::from((rms / target - 1.0).abs() <= 0.1);
        }
    }
    println!(
        "worst band fraction {worst_fraction:.3}, worst RMS error {:.1} %",
        worst_rms_err * 100.0
    );
    let mean_rms = rms_all.iter().sum::<f64>() / rms_all.len() as f64;
    println!("mean 10-s RMS over 30 windows {:.1} µm", mean_rms * 1e6);
    assert!(
        (mean_rms / target - 1.0).abs() < 0.03,
        "mean RMS {mean_rms}"
    );
    assert!(worst_fraction >= 0.9, "band fraction {worst_fraction}");
    // The RMS over a 10 s window of a 6 Hz-wide random process is itself random (over 600
    // windows: sd 3.3 %, 0.7 % of them beyond 10 %), so the test asks for 10 % in at least 28 of
    // these 30 windows and 15 % in all.
    assert!(within_10 >= 28, "only {within_10}/30 windows within 10 %");
    assert!(worst_rms_err <= 0.15, "RMS error {worst_rms_err}");
}

#[test]
fn tremor_velocity_is_the_derivative_of_its_position() {
    let op = Operator::new(OperatorParams::default(), 11).unwrap();
    let h = 1e-6;
    for &t in &[0.0, 0.37, 5.2] {
        let (_, v) = op.tremor_at(t);
        let fd = (op.tremor_at(t + h).0 - op.tremor_at(t - h).0) / (2.0 * h);
        assert!(
            (v - fd).norm() < 1e-6 * v.norm().max(1e-3),
            "{v:?} vs {fd:?}"
        );
    }
}

#[test]
fn unassisted_kinematic_loop_matches_the_paper() {
    // docs/references.md §4: unassisted depth 0.77 ± 0.29 mm, horizontal 1.08 ± 0.41 mm, combined 1.380 mm
    // (mean distance to the path over a run, 5 repetitions). The burr rigidly follows the
    // target here (no handle dynamics).
    let params = OperatorParams::default();
    let reps = 20;
    let open_loop = OperatorParams {
        correction_gain: 0.0,
        ..OperatorParams::default()
    };
    let ol: f64 = (0..reps)
        .map(|seed| {
            let run = unassisted_run(&open_loop, 1000 + seed, 10.0);
            run.iter().map(|p| p.y.hypot(p.z)).sum::<f64>() / run.len() as f64 * 1e3
        })
        .sum::<f64>()
        / reps as f64;
    println!("without corrections: combined {ol:.3} mm");
    for order in [1, 2] {
        let p = OperatorParams {
            drift_order: order,
            ..OperatorParams::default()
        };
        let c: f64 = (0..reps)
            .map(|seed| {
                let run = unassisted_run(&p, 1000 + seed, 10.0);
                run.iter().map(|p| p.y.hypot(p.z)).sum::<f64>() / run.len() as f64 * 1e3
            })
            .sum::<f64>()
            / reps as f64;
        println!("drift order {order} with corrections: combined {c:.3} mm");
    }
    let (mut depth, mut horiz, mut comb) = (vec![], vec![], vec![]);
    for seed in 0..reps {
        let run = unassisted_run(&params, 1000 + seed, 10.0);
        let n = run.len() as f64;
        depth.push(run.iter().map(|p| p.z.abs()).sum::<f64>() / n * 1e3);
        horiz.push(run.iter().map(|p| p.y.abs()).sum::<f64>() / n * 1e3);
        comb.push(run.iter().map(|p| p.y.hypot(p.z)).sum::<f64>() / n * 1e3);
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        (m, sd)
    };
    let (d, sd_d) = stats(&depth);
    let (h, sd_h) = stats(&horiz);
    let (c, sd_c) = stats(&comb);
    println!("unassisted depth {d:.3} ± {sd_d:.3} mm, horizontal {h:.3} ± {sd_h:.3} mm, combined {c:.3} ± {sd_c:.3} mm");
    // Calibrated: within 0.1 mm of the paper's means (well inside its ± sd).
    assert!((d - 0.77).abs() < 0.1, "depth {d}");
    assert!((h - 1.08).abs() < 0.1, "horizontal {h}");
}

#[test]
fn validation_names_the_field() {
    let cases: Vec<(OperatorParams, &str)> = vec![
        (
            OperatorParams {
                speed_m_s: f64::NAN,
                ..Default::default()
            },
            "speed_m_s",
        ),
        (
            OperatorParams {
                drift_rms_m: [0.0, -1e-3, 0.0],
                ..Default::default()
            },
            "drift_rms_m[1]",
        ),
        (
            OperatorParams {
                drift_corner_hz: 0.0,
                ..Default::default()
            },
            "drift_corner_hz",
        ),
        (
            OperatorParams {
                visual_delay_s: -0.1,
                ..Default::default()
            },
            "visual_delay_s",
        ),
        (
            OperatorParams {
                correction_gain: 1.5,
                ..Default::default()
            },
            "correction_gain",
        ),
        (
            OperatorParams {
                correction_duration_s: 0.0,
                ..Default::default()
            },
            "correction_duration_s",
        ),
        (
            OperatorParams {
                correction_interval_s: f64::INFINITY,
                ..Default::default()
            },
            "correction_interval_s",
        ),
        (
            OperatorParams {
                tremor_rms_m: -1e-6,
                ..Default::default()
            },
            "tremor_rms_m",
        ),
        (
            OperatorParams {
                tremor_components: 0,
                ..Default::default()
            },
            "tremor_components",
        ),
        (
            OperatorParams {
                tremor_band_hz: [12.0, 6.0],
                ..Default::default()
            },
            "tremor_band_hz",
        ),
        (
            OperatorParams {
                start_offset_m: [0.0, 0.0, f64::NAN],
                ..Default::default()
            },
            "start_offset_m[2]",
        ),
    ];
    for (p, field) in cases {
        let e = Operator::new(p, 0).unwrap_err();
        assert_eq!(e.0.len(), 1, "{e}");
        assert_eq!(e.0[0].key, format!("operator.{field}"), "{e}");
        assert!(e.to_string().contains(field));
    }
    assert!(Operator::new(OperatorParams::default(), 0).is_ok());
    let h = HandImpedance {
        damping_n_s_m: -1.0,
        ..Default::default()
    };
    assert_eq!(h.validate().unwrap_err().0[0].key, "hand.damping_n_s_m");
}

#[test]
fn params_deserialize_with_defaults_and_reject_unknown_fields() {
    let p: OperatorParams = serde_json::from_str(r#"{"speed_m_s": 0.003}"#).unwrap();
    assert_eq!(p.speed_m_s, 0.003);
    assert_eq!(p.visual_delay_s, 0.2);
    let e = serde_json::from_str::<OperatorParams>(r#"{"sped_m_s": 0.003}"#).unwrap_err();
    assert!(e.to_string().contains("sped_m_s"), "{e}");
    let h: HandImpedance = serde_json::from_str(r#"{"mass_kg": 0.2}"#).unwrap();
    assert_eq!(h.stiffness_n_m, 500.0);
}

#[test]
fn hand_impedance_is_a_spring_damper() {
    let h = HandImpedance::default();
    let f = h.force(
        &Vector3::new(1e-3, 0.0, 0.0),
        &Vector3::new(0.0, 0.01, 0.0),
        &Vector3::zeros(),
        &Vector3::zeros(),
    );
    assert!((f - Vector3::new(0.5, 0.06, 0.0)).norm() < 1e-12);
    assert!((h.transmissibility(1.07, 0.0) - 1.0).abs() < 1e-12);
    let t8 = h.transmissibility(1.07, 8.0);
    println!("tremor transmissibility at 8 Hz (1.07 kg device): {t8:.3}");
    assert!(t8 < 0.5);
}

#[test]
fn replay_interpolates_and_holds() {
    let text = "t_s,x_mm,y_mm,z_mm\n0,0,0,0\n1,2,4,-2\n\n# comment\n3, 2, 0, 0\n";
    let r = Replay::from_csv_str(text, "mem.csv").unwrap();
    assert_eq!(r.len(), 3);
    assert_eq!(r.span(), (0.0, 3.0));
    assert!((r.at(0.5) - Vector3::new(1e-3, 2e-3, -1e-3)).norm() < 1e-15);
    assert!((r.at(2.0) - Vector3::new(2e-3, 2e-3, -1e-3)).norm() < 1e-15);
    assert_eq!(r.at(-1.0), Vector3::zeros());
    assert_eq!(r.at(9.0), Vector3::new(2e-3, 0.0, 0.0));
}

#[test]
fn replay_rejects_malformed_csv_with_file_and_line() {
    let cases = [
        ("t,x,y,z\n0,0,0,0\n", 1, "header"),
        (
            "t_s,x_mm,y_mm,z_mm\n0,0,0,0\n1,0,0\n",
            3,
            "4 comma-separated",
        ),
        ("t_s,x_mm,y_mm,z_mm\n0,0,0,0\n1,0,abc,0\n", 3, "y_mm"),
        ("t_s,x_mm,y_mm,z_mm\n0,0,0,0\n1,0,NaN,0\n", 3, "not finite"),
        (
            "t_s,x_mm,y_mm,z_mm\n0,0,0,0\n1,0,0,0\n1,0,0,0\n",
            4,
            "increase",
        ),
        ("t_s,x_mm,y_mm,z_mm\n", 1, "no data"),
    ];
    for (text, line, what) in cases {
        let e = Replay::from_csv_str(text, "hand.csv").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with(&format!("hand.csv:{line}:")), "{msg}");
        assert!(msg.contains(what), "{msg}");
    }
    let dir = std::env::temp_dir().join(format!("surgbench-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.csv");
    std::fs::write(&path, "t_s,x_mm,y_mm,z_mm\n0,0,0,0\n-1,0,0,0\n").unwrap();
    let msg = Replay::from_csv_file(&path).unwrap_err().to_string();
    assert!(msg.contains("bad.csv:3:"), "{msg}");
    let missing = Replay::from_csv_file(dir.join("missing.csv"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("missing.csv"), "{missing}");
    std::fs::remove_dir_all(&dir).unwrap();
}
