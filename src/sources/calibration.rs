//! A unit's calibration file (`robot.calibration`): the identified kinematics that
//! `surgbench experiment calibration --out FILE` writes and the controller's IK then uses.

use controller::asbuilt::{AsBuilt, N_PARAMS};
use controller::handheld::HandheldGeometry;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format tag of a calibration file.
pub const FORMAT: &str = "surgbench-calibration/1";

/// A calibration file: the identified parameters of one unit and the geometry it was made to.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// [`FORMAT`].
    pub format: String,
    /// The nominal geometry (mm): r, R, L, e, stroke.
    pub nominal_mm: NominalMm,
    /// The identified parameters by name ([`AsBuilt::param_names`]; m, or the axis tilts).
    pub params: std::collections::BTreeMap<String, f64>,
}

/// The nominal geometry a calibration belongs to (mm).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NominalMm {
    /// r.
    pub r: f64,
    /// R.
    #[serde(rename = "R")]
    pub big_r: f64,
    /// L.
    #[serde(rename = "L")]
    pub l: f64,
    /// e.
    pub e: f64,
    /// Stroke.
    pub stroke: f64,
}

impl NominalMm {
    /// Of `g`.
    pub fn of(g: &HandheldGeometry) -> NominalMm {
        NominalMm {
            r: g.r_m * 1e3,
            big_r: g.big_r_m * 1e3,
            l: g.l_m * 1e3,
            e: g.e_m * 1e3,
            stroke: g.stroke_m * 1e3,
        }
    }
}

impl CalibrationFile {
    /// The file of identified kinematics `k` of a unit made to `g`.
    pub fn of(k: &AsBuilt, g: &HandheldGeometry) -> CalibrationFile {
        let p = k.params();
        CalibrationFile {
            format: FORMAT.into(),
            nominal_mm: NominalMm::of(g),
            params: AsBuilt::param_names()
                .iter()
                .zip(p)
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
        }
    }
}

/// Reads and checks a calibration file: its format, all 18 finite parameters, a unit that
/// assembles at home, and (when given) the robot's nominal geometry within 1 µm. The error says
/// what is wrong (the caller names the file and key).
pub fn read_calibration(
    path: &Path,
    nominal: Option<&HandheldGeometry>,
) -> Result<AsBuilt, String> {
    if let Some(why) = crate::output::unreadable(path, 1 << 20) {
        return Err(format!("{} {why}", path.display()));
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let f: CalibrationFile =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if f.format != FORMAT {
        return Err(format!("format {:?}, expected {FORMAT:?}", f.format));
    }
    let names = AsBuilt::param_names();
    let mut p = [0.0; N_PARAMS];
    for (i, n) in names.iter().enumerate() {
        let v = *f
            .params
            .get(*n)
            .ok_or_else(|| format!("params.{n} is missing"))?;
        if !v.is_finite() {
            return Err(format!("params.{n} = {v}: must be a finite number"));
        }
        p[i] = v;
    }
    if let Some(extra) = f.params.keys().find(|k| !names.contains(&k.as_str())) {
        return Err(format!(
            "params.{extra}: must be one of {}",
            names.join(", ")
        ));
    }
    if let Some(g) = nominal {
        let n = NominalMm::of(g);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-3;
        if !(close(n.r, f.nominal_mm.r)
            && close(n.big_r, f.nominal_mm.big_r)
            && close(n.l, f.nominal_mm.l)
            && close(n.e, f.nominal_mm.e)
            && close(n.stroke, f.nominal_mm.stroke))
        {
            return Err(format!(
                "nominal_mm = r {}, R {}, L {}: another robot's calibration (this robot: r {}, R {}, L {})",
                f.nominal_mm.r, f.nominal_mm.big_r, f.nominal_mm.l, n.r, n.big_r, n.l
            ));
        }
    }
    let stroke = f.nominal_mm.stroke * 1e-3;
    let k = AsBuilt::from_params(&p, stroke);
    k.fk(&nalgebra::Vector3::repeat(0.5 * stroke))
        .map_err(|e| format!("the identified unit does not assemble at mid-stroke: {e}"))?;
    Ok(k)
}
