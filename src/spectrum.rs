//! Tremor attenuation: the power of the burr's motion in the tremor band (6–12 Hz, docs/references.md §6)
//! relative to the handle's, from Welch's averaged periodograms of the two trajectories.
//!
//! Welch (1967): segments of 1024 samples (about 1 Hz resolution at 1 kHz) overlapping by half,
//! each detrended (least-squares line removed: the voluntary 2 mm/s motion would otherwise leak
//! into every bin) and Hann-windowed; the band's power is the sum of the periodogram's bins
//! whose centre frequency lies in the band, summed over the three axes. Only those few bins are
//! needed, so each is computed by a direct DFT (cheaper here than a whole FFT, and no crate).
//! The window's normalisation cancels in the ratio.

use nalgebra::Vector3;

/// Welch segment length (samples).
pub const SEGMENT: usize = 1024;

/// The tremor band (Hz), docs/references.md §6.
pub const TREMOR_BAND_HZ: [f64; 2] = [6.0, 12.0];

/// Power of `x` (one sample per `dt` s) in `band` (Hz), summed over the axes, by Welch's
/// method; `None` if the signal is shorter than one segment.
pub fn band_power(x: &[Vector3<f64>], dt: f64, band: [f64; 2]) -> Option<f64> {
    let n = SEGMENT;
    if x.len() < n || dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let fs = 1.0 / dt;
    let k_lo = (band[0] * n as f64 / fs).ceil() as usize;
    let k_hi = ((band[1] * n as f64 / fs).floor() as usize).min(n / 2);
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect();
    // Least-squares line over i = 0..n: slope from Σ(i − ī)(x − x̄) / Σ(i − ī)².
    let i_mean = (n - 1) as f64 / 2.0;
    let s_ii: f64 = (0..n).map(|i| (i as f64 - i_mean).powi(2)).sum();
    // The bins' (sin, cos) of w·i, the same for every segment and axis: computed once.
    let twiddles: Vec<Vec<(f64, f64)>> = (k_lo..=k_hi)
        .map(|k| {
            let w = std::f64::consts::TAU * k as f64 / n as f64;
            (0..n).map(|i| (w * i as f64).sin_cos()).collect()
        })
        .collect();
    let mut total = 0.0;
    let mut segments = 0usize;
    let mut seg = vec![0.0; n];
    let mut start = 0;
    while start + n <= x.len() {
        // The axis indexes the samples' components, not a slice of axes.
        #[allow(clippy::needless_range_loop)]
        for axis in 0..3 {
            let mean = (0..n).map(|i| x[start + i][axis]).sum::<f64>() / n as f64;
            let slope = (0..n)
                .map(|i| (i as f64 - i_mean) * (x[start + i][axis] - mean))
                .sum::<f64>()
                / s_ii;
            for i in 0..n {
                seg[i] = (x[start + i][axis] - mean - slope * (i as f64 - i_mean)) * window[i];
            }
            for bin in &twiddles {
                let (mut re, mut im) = (0.0, 0.0);
                for (v, &(s, c)) in seg.iter().zip(bin) {
                    re += v * c;
                    im -= v * s;
                }
                total += re * re + im * im;
            }
        }
        segments += 1;
        start += n / 2;
    }
    Some(total / segments as f64)
}

/// Attenuation (dB) of the tremor band from the handle's motion to the burr's:
/// 10 log10(P_handle / P_burr); `None` when either trajectory is too short or the handle does
/// not move in the band.
pub fn tremor_attenuation_db(
    handle: &[Vector3<f64>],
    burr: &[Vector3<f64>],
    dt: f64,
) -> Option<f64> {
    let h = band_power(handle, dt, TREMOR_BAND_HZ)?;
    let b = band_power(burr, dt, TREMOR_BAND_HZ)?;
    (h > 0.0 && b > 0.0).then(|| 10.0 * (h / b).log10())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, a: f64, n: usize, dt: f64, ramp: f64) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                Vector3::new(
                    a * (std::f64::consts::TAU * f * t).sin() + ramp * t,
                    0.0,
                    0.0,
                )
            })
            .collect()
    }

    #[test]
    fn a_tenfold_smaller_tremor_is_20_db_down_and_a_ramp_does_not_leak() {
        let dt = 1e-3;
        let handle = sine(9.0, 1e-4, 10_000, dt, 2e-3);
        let burr = sine(9.0, 1e-5, 10_000, dt, 2e-3);
        let db = tremor_attenuation_db(&handle, &burr, dt).unwrap();
        assert!((db - 20.0).abs() < 0.1, "{db}");
        // A signal outside the band carries (almost) no band power.
        let slow = sine(1.0, 1e-3, 10_000, dt, 2e-3);
        let p_in = band_power(&handle, dt, TREMOR_BAND_HZ).unwrap();
        let p_out = band_power(&slow, dt, TREMOR_BAND_HZ).unwrap();
        assert!(p_out < 1e-2 * p_in, "{p_out} vs {p_in}");
        assert!(band_power(&handle[..500], dt, TREMOR_BAND_HZ).is_none());
    }
}
