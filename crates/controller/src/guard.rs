//! A safety guard around any handheld law: it watches the burr the law commands against the
//! safety boundary above the dura, and the tracking, and overrides the law when either fails.
//!
//! * **Near the boundary**: when the burr's lowest point, predicted from the poses (the
//!   guard's own estimators — the tracker's samples alone, and the handle's IMU fused with
//!   them when it has one — and the law's estimate if it has one: the lowest clearance, less
//!   the disagreement of the guard's two views, [`vouched`]) and
//!   the command, comes within `margin_m` of the boundary plane, the command is lifted along
//!   the boundary's normal back to the margin: the advance into the boundary stops, the
//!   motion along it goes on. When the burr itself
//!   (its encoders, in the same views) comes within half the margin, the spindle stops too
//!   (a burr that does not spin rests on the bone instead of cutting into it) until it has
//!   been three quarters of the margin clear for `restart_dwell_s` (the lift takes it to the
//!   whole margin): a spindle restarted against a hand still pushing plunges the burr at tens
//!   of mm/s, faster than the drives lift it, so the restart waits for the tracker to confirm
//!   what the IMU's view says. Meanwhile it holds the command it had when the burr went too
//!   deep (lifted from there): the law's command would move the handle, not the burr.
//! * **Tracking lost**: when no complete tracker sample (base and bone markers) was taken for
//!   longer than `tracking_loss_s`, the spindle stops (no cutting) and the robot holds its last
//!   command, until tracking returns.
//! * **Drive fault**: when a slider's encoder stays more than `following_error_m` from its
//!   command for `following_time_s` (a stalled drive, a lost encoder), or jumps faster than the
//!   drive can move (an encoder glitch), the robot can no longer keep the burr where the law
//!   wants it: the spindle stops and the robot holds, for the rest of the run (a drive fault
//!   needs the surgeon's reset).
//!
//! Like the laws it wraps, it sees measurements only.

pub use crate::boundary::{Boundary, SafetySurface};
use crate::estimator::EstimatorParams;
/// The guard's state lives with the outputs that carry it (so `fixture` needs nothing of
/// `guard`).
pub use crate::fixture::GuardState;
use crate::fixture::{
    limit_command, CommandLimits, Controller, Estimate, Estimator, Inputs, Outputs, ToolModel,
};
use crate::handheld::HandheldGeometry;
use nalgebra::{Point3, Vector3};

/// The guard's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct GuardParams {
    /// The burr's lowest point is kept at least this far above the boundary (m).
    pub margin_m: f64,
    /// Tracking is lost after this long without a complete sample (s).
    pub tracking_loss_s: f64,
    /// Burr radius (m).
    pub burr_radius_m: f64,
    /// The safety boundary as the system knows it (bone-marker frame).
    pub boundary: Boundary,
    /// How far ahead the burr is predicted with the base's velocity estimate (s).
    pub lookahead_s: f64,
    /// A slider's encoder this far from its command (m) ...
    pub following_error_m: f64,
    /// ... for this long (s) is a drive fault.
    pub following_time_s: f64,
    /// The drives' top speed (m/s): an encoder moving faster has glitched.
    pub max_slider_speed_m_s: f64,
    /// A burr too deep is let cut again only after every view has had it clear this long (s).
    pub restart_dwell_s: f64,
    /// The tracker view's and the IMU view's clearances may differ by this many sd of the
    /// tracker view's prediction before the guard takes the excess off the clearance.
    pub disagreement_sigmas: f64,
}

/// The smallest slope (the gradient's z) a surface's lift is stretched by: a boundary met
/// at more than 75° from the retraction is retracted from by at most four times the lift.
const RETRACT_MIN_SLOPE: f64 = 0.25;

/// A law with a guard around it.
#[derive(Clone)]
pub struct Guarded {
    inner: Box<dyn Controller + Send>,
    params: GuardParams,
    geometry: HandheldGeometry,
    limits: CommandLimits,
    tool: ToolModel,
    /// The guard's own view from the tracker alone (independent of the law's and of any IMU):
    /// `predictive_fixture`'s filters of both markers.
    tracker_view: Estimator,
    /// Its view of the handle's IMU fused with the tracker (`imu_fusion`'s estimator), when
    /// the handle has one.
    imu_view: Option<Estimator>,
    last_complete_t: Option<f64>,
    held: Option<Vector3<f64>>,
    q_cmd: Option<Vector3<f64>>,
    last_t: Option<f64>,
    last_encoders: Option<Vector3<f64>>,
    /// Since when the following error has been beyond its bound.
    following_since: Option<f64>,
    drive_fault: bool,
    /// Whether the burr is too deep to cut (with hysteresis: half the margin in, three
    /// quarters out for `restart_dwell_s`; the lift brings it to the whole margin).
    too_deep: bool,
    /// The command held while the burr is too deep (the law's is set aside until it is
    /// clear). Following the law's command into a burr resting on the bone moved the handle
    /// instead: on the L4 lamina (`sweeps/safety_lamina.toml`, guarded `virtual_fixture` seed
    /// 376) the fixture's compensation shook the base by ±0.8 mm at 10 Hz, which the tracker's
    /// 20 Hz view could not follow (its clearance 1–3 mm off, so the views disagreed and the
    /// spindle stayed stopped), and each lift lowered the hand instead of raising the burr (the
    /// drives pulled the handle down through the burr the bone held, 4–5 mm below the hand's
    /// target, its learned load 0.02 N): the sliders spent their 12.5 mm of stroke in 4 s and
    /// the hand then pushed the burr through the hole it had ground (2.9 mm into the dura).
    deep_hold: Option<Vector3<f64>>,
    /// Since when a burr too deep has been clear (three quarters of the margin).
    clear_since: Option<f64>,
    /// The IMU view's resets so far ([`Estimator::imu_resets`]).
    imu_resets: usize,
    /// Latched at the IMU view's first reset: from then on the tracker view counts at its
    /// lower bound when the guard lifts the command ([`vouched_low`]).
    imu_suspect: bool,
}

impl Guarded {
    /// `inner` guarded, for the robot `g` with its command limits and the tool the law
    /// believes in; `estimator` sets the guard's own filters, and with `imu` it also fuses the
    /// handle's IMU (the lowest clearance of its views and the law's decides).
    pub fn new(
        inner: Box<dyn Controller + Send>,
        params: GuardParams,
        g: &HandheldGeometry,
        limits: CommandLimits,
        tool: ToolModel,
        estimator: EstimatorParams,
        imu: bool,
    ) -> Guarded {
        Guarded {
            inner,
            params,
            geometry: *g,
            limits,
            tool,
            tracker_view: Estimator::predictive(estimator),
            imu_view: imu.then(|| Estimator::imu_fusion(estimator)),
            last_complete_t: None,
            held: None,
            q_cmd: None,
            last_t: None,
            last_encoders: None,
            following_since: None,
            drive_fault: false,
            too_deep: false,
            deep_hold: None,
            clear_since: None,
            imu_resets: 0,
            imu_suspect: false,
        }
    }

    /// The command limits with the rate capped at the drives' top speed: the guard never asks
    /// the drives for more than they can do, so its own retraction cannot look like a
    /// following-error fault (a 1.5 mm lift at the law's 50 mm/s against 23.7 mm/s drives
    /// left the encoders more than 1 mm behind for over 20 ms: a false drive fault).
    fn drive_limits(&self) -> CommandLimits {
        CommandLimits {
            max_rate_m_s: self
                .limits
                .max_rate_m_s
                .min(self.params.max_slider_speed_m_s),
            ..self.limits
        }
    }

    /// Whether the drives have failed: an encoder far from its command for too long, or one
    /// that jumped faster than its drive can move.
    fn drive_check(&mut self, t: f64, dt: f64, enc: &Vector3<f64>) -> bool {
        let p = &self.params;
        if let (Some(q), Some(e0)) = (self.q_cmd, self.last_encoders) {
            let jump = (enc - e0).amax();
            // Two ticks of the faster of the drive's top speed and the command's rate limit,
            // and a micrometre for the encoder's counts.
            let speed = p.max_slider_speed_m_s.max(self.limits.max_rate_m_s);
            if dt > 0.0 && jump > 2.0 * speed * dt + 1e-6 {
                self.drive_fault = true;
            }
            if (q - enc).amax() > p.following_error_m {
                let since = *self.following_since.get_or_insert(t);
                if t - since >= p.following_time_s {
                    self.drive_fault = true;
                }
            } else {
                self.following_since = None;
            }
        }
        self.last_encoders = Some(*enc);
        self.drive_fault
    }

    /// Clearance (m) of the burr's lowest point above the boundary, the burr centre at
    /// `burr_base` (base frame) and the poses `e`, `lookahead_s` ahead.
    fn clearance(&self, e: &Estimate, burr_base: &Point3<f64>) -> f64 {
        let p = &self.params;
        let mut world = e.base * burr_base;
        if let Some(v) = e.base_velocity {
            world += v * p.lookahead_s;
        }
        match &p.boundary {
            Boundary::Plane { point, normal } => {
                let lowest = e.bone.inverse() * world - normal * p.burr_radius_m;
                (lowest - point).dot(normal)
            }
            surface => surface.distance(&(e.bone.inverse() * world)).0 - p.burr_radius_m,
        }
    }

    /// The clearance of the burr centre `burr_base` in each of `views` (NaN where a view is
    /// missing).
    fn clearances(&self, views: &[Option<Estimate>; 3], burr_base: &Point3<f64>) -> [f64; 3] {
        views.map(|v| v.map_or(f64::NAN, |e| self.clearance(&e, burr_base)))
    }

    /// How far apart the tracker view's and the IMU view's clearances of the burr centre
    /// `burr_base` may be at `t` without one of them being wrong (m): `disagreement_sigmas` sd
    /// of the tracker view's prediction (its constant-velocity filter's covariance carried to
    /// `t`) along the boundary's normal, of its translation and, at the burr, of its rotation.
    /// The IMU view's own error is far smaller while it is right.
    fn tolerance(&self, t: f64, e: &Estimate, burr_base: &Point3<f64>) -> f64 {
        let Some((sp, sr)) = self.tracker_view.base_sd_at(t) else {
            return 0.0;
        };
        let at = e.bone.inverse() * (e.base * burr_base);
        let n = e.bone.rotation * self.params.boundary.distance(&at).1;
        let along = n.component_mul(&sp).norm();
        let turn = burr_base.coords.norm() * sr.amax();
        self.params.disagreement_sigmas * along.hypot(turn)
    }

    /// The slider positions that put the burr centre `burr_base`, of clearance `c` in the
    /// poses `e`, back at the margin along the boundary's normal.
    fn lifted(&self, e: &Estimate, burr_base: &Point3<f64>, c: f64) -> Option<Vector3<f64>> {
        let p = &self.params;
        let lift = (p.margin_m - c).max(0.0);
        let at = e.bone.inverse() * (e.base * burr_base);
        let lifted_bone = match &p.boundary {
            Boundary::Plane { normal, .. } => at + normal * lift,
            // Out of the bone (its marker's z, the way the burr came in) rather than along the
            // distance's gradient: near a tube the gradient points sideways, into bone a burr
            // that does not spin cannot enter (measured: lifted along the gradient, a lamina
            // run's burr stayed too deep for 7 s with the spindle stopped). The lift is
            // stretched by the gradient's slope so that, to first order, it restores `lift`.
            surface => {
                let n = surface.distance(&at).1;
                at + Vector3::z() * (lift / n.z.max(RETRACT_MIN_SLOPE))
            }
        };
        let lifted_base = e.base.inverse() * (e.bone * lifted_bone);
        self.tool.ik(&lifted_base.coords).ok()
    }
}

/// The clearance the guard can vouch for, from its views' clearances `c` (its tracker view, its
/// IMU view, the law's; NaN where a view is missing): the lowest, less the part of its own two
/// views' disagreement beyond `tolerance` ([`Guarded::tolerance`]). The tracker's and the
/// IMU's errors are independent: while they agree the lowest is right to within the smaller
/// error, but when they part by more than the tracker's extrapolation explains, one of them is
/// wrong by about the excess and the guard cannot tell which (an IMU bias jump misleads the
/// IMU's view by a millimetre within a frame while the tracker's extrapolation can be half of
/// that off), so it assumes the lowest is wrong by that much too. Measured: at `imu_fusion`'s
/// crossing on IMU-fault seed 63 the IMU's view was 1.0–1.4 mm high and the tracker's 0.65 mm
/// high when the burr crossed.
fn vouched(c: &[f64; 3], tolerance: f64) -> Option<f64> {
    let lowest = c
        .iter()
        .copied()
        .filter(|x| !x.is_nan())
        .min_by(f64::total_cmp)?;
    let excess = ((c[0] - c[1]).abs() - tolerance).max(0.0);
    Some(if excess.is_nan() {
        lowest
    } else {
        lowest - excess
    })
}

/// What the guard lifts the command to once its IMU view has reset (it latches that distrust):
/// the lowest view less the whole of its two views' disagreement, and no higher than the
/// tracker view's lower bound (its clearance less `tolerance`, its prediction's sd times
/// `disagreement_sigmas`). [`vouched`] credits the tracker view's sd to the disagreement
/// because the IMU view's own error is far smaller while it is right; an IMU whose bias has
/// jumped once may jump back, and then that credit is unfounded: its view and the tracker's
/// lagging one can agree while both are half a millimetre high (`sweeps/safety_imu.toml`,
/// `locked` seed 2: both held at 0.43 mm of clearance for 90 ms while the burr crossed), or
/// part while both are wrong by more than the margin (seed 209, 61 ms after the jump back: the
/// IMU view 1.4 mm high, the tracker's 2.5 mm, a hand reversing at 17 mm/s between frames;
/// the lowest less the whole disagreement was within 0.3 mm of the truth). The spindle stop
/// keeps the plain vouched clearance; always lifting to the tracker view's lower bound cost
/// `imu_fusion` 0.3 mm of combined error (docs/scenarios.md, "Beyond the paper's controller", fixes 8
/// and 9).
fn vouched_low(c: &[f64; 3], tolerance: f64) -> Option<f64> {
    let v = vouched(c, 0.0)?;
    let low = c[0] - tolerance;
    Some(if low.is_nan() { v } else { v.min(low) })
}

impl Controller for Guarded {
    fn update(&mut self, inputs: &Inputs) -> Outputs {
        let mut out = self.inner.update(inputs);
        let dt = self.last_t.map_or(0.0, |t0| inputs.t - t0);
        self.last_t = Some(inputs.t);
        self.tracker_view.feed(inputs);
        if let Some(e) = &mut self.imu_view {
            e.feed(inputs);
        }
        if let Some(m) = &inputs.tracker {
            if m.base.is_some() && m.bone.is_some() {
                self.last_complete_t = Some(m.t_measured);
            }
        }
        let previous = self.q_cmd.unwrap_or(out.q_cmd);
        let age = self
            .last_complete_t
            .map_or(f64::INFINITY, |t0| inputs.t - t0);
        let mut state;
        let mut law_offset = out.velocity_offset.take();
        if self.drive_check(inputs.t, dt, &inputs.encoders) {
            let held = *self.held.get_or_insert(previous);
            out.q_cmd = held;
            out.spindle_on = false;
            state = GuardState::DriveFault;
        } else if age > self.params.tracking_loss_s {
            // Hold where the robot was commanded when tracking was lost; no cutting.
            let held = *self.held.get_or_insert(previous);
            out.q_cmd = held;
            out.spindle_on = false;
            state = GuardState::TrackingLost;
        } else {
            self.held = None;
            // The guard's own views (the tracker alone; the IMU fused with it, if it has
            // one) and the law's estimate if it has one: the lowest clearance decides, so an
            // IMU misled by its bias jump is still caught by the tracker's view, and the
            // tracker's lag between frames by the IMU's.
            let views = [
                self.tracker_view.at(inputs.t),
                self.imu_view.as_ref().and_then(|e| e.at(inputs.t)),
                out.estimate,
            ];
            // Where the burr is, from its encoders: the drives lag a command (a plunge when
            // the spindle restarts against a hand pushing on a held burr), so the command's
            // clearance alone says nothing of the burr's.
            let burr_at = |q: &Vector3<f64>| self.tool.burr(q).ok().map(Point3::from);
            let burr = burr_at(&inputs.encoders);
            let per_view = burr.as_ref().map(|b| self.clearances(&views, b));
            out.guard_clearance = per_view;
            let tolerance = match (&views[0], &burr) {
                (Some(e), Some(b)) => self.tolerance(inputs.t, e, b),
                _ => 0.0,
            };
            let measured = per_view.as_ref().and_then(|c| vouched(c, tolerance));
            let margin = self.params.margin_m;
            // The IMU view caught wrong (a tracker sample its fusion could not explain: a bias
            // jump) is wrong for a frame more while it relearns the bias, and the tracker's view
            // cannot see a hand moving between frames: neither vouches for the burr, so the
            // spindle stops until both have had it clear for the dwell. (`predictive_fixture`
            // IMU-fault seed 41: the bias jump ends, the IMU view resets 66 ms later and is
            // still 2.8 mm high 50 ms after that, while the tracker's lags a hand moving down at
            // 17 mm/s by 1.5 mm: the burr crossed with both views clear.)
            let resets = self.imu_view.as_ref().and_then(|e| e.imu_resets());
            if let Some(n) = resets {
                if n > self.imu_resets {
                    self.imu_resets = n;
                    self.imu_suspect = true;
                    self.too_deep = true;
                    self.clear_since = None;
                }
            }
            if let Some(c) = measured {
                if c < 0.5 * margin {
                    self.too_deep = true;
                }
                // A burr too deep cuts again once it has been clear for the dwell.
                self.clear_since = (self.too_deep && c > 0.75 * margin)
                    .then(|| self.clear_since.unwrap_or(inputs.t));
                if self
                    .clear_since
                    .is_some_and(|t0| inputs.t - t0 >= self.params.restart_dwell_s)
                {
                    self.too_deep = false;
                    self.clear_since = None;
                }
            }
            // A burr too deep does not spin and rests on the bone: the drives then push between
            // a burr the bone holds and a compliant hand, so the law's command moves the handle
            // instead of the burr. The guard holds the command it had when the burr went too
            // deep (lifted from there, below), so that neither the law's compensation of the
            // base's motion nor its drift of the handle feeds back through the bone
            // ([`Guarded::deep_hold`]).
            if self.too_deep {
                out.q_cmd = *self.deep_hold.get_or_insert(previous);
                law_offset = None;
            } else {
                self.deep_hold = None;
            }
            // The command's burr, lifted in the view with the lowest clearance by what the
            // guard can vouch for; a lift beyond the stroke holds the last command (no deeper).
            let lowest = burr_at(&out.q_cmd).and_then(|b| {
                let c = self.clearances(&views, &b);
                let low = (0..3)
                    .filter(|&i| !c[i].is_nan())
                    .min_by(|&i, &j| c[i].total_cmp(&c[j]))?;
                let v = if self.imu_suspect {
                    vouched_low(&c, tolerance)?
                } else {
                    vouched(&c, tolerance)?
                };
                let lift = views[low].and_then(|e| self.lifted(&e, &b, v));
                Some((v, lift.unwrap_or(previous)))
            });
            match lowest {
                Some((c, q_lift)) if c < margin => {
                    out.q_cmd =
                        limit_command(&self.geometry, &self.drive_limits(), &previous, &q_lift, dt);
                    state = GuardState::Retracting;
                }
                _ => {
                    // Back to the law's command, at most at the drives' speed.
                    let q = limit_command(
                        &self.geometry,
                        &self.drive_limits(),
                        &previous,
                        &out.q_cmd,
                        dt,
                    );
                    if q == out.q_cmd {
                        out.velocity_offset = law_offset;
                    }
                    out.q_cmd = q;
                    state = GuardState::Clear;
                }
            }
            if self.too_deep {
                out.spindle_on = false;
                state = GuardState::TooDeep;
            }
        }
        self.q_cmd = Some(out.q_cmd);
        out.tracking_age_s = age;
        out.guard = Some(state);
        out
    }

    fn name(&self) -> &'static str {
        "guarded"
    }

    fn clone_box(&self) -> Box<dyn Controller + Send> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture::{home_q, PlannedPath, TrackerMeasurement, VirtualFixture};
    use crate::handheld;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn estimator() -> EstimatorParams {
        crate::estimator::tests::params()
    }

    /// The tests' guard settings: a 0.5 mm margin over a plane boundary 4 mm deep.
    fn params() -> GuardParams {
        GuardParams {
            margin_m: 5e-4,
            tracking_loss_s: 0.1,
            burr_radius_m: 1.5e-3,
            boundary: Boundary::Plane {
                point: Point3::new(0.0, 0.0, -0.004),
                normal: Vector3::z(),
            },
            lookahead_s: 0.0,
            following_error_m: 1e-3,
            following_time_s: 0.02,
            max_slider_speed_m_s: 0.0237,
            restart_dwell_s: 0.1,
            disagreement_sigmas: 2.0,
        }
    }

    fn guarded(g: &HandheldGeometry) -> Guarded {
        let path = PlannedPath::segment(
            Point3::new(-0.01, 0.0, -0.001),
            Point3::new(0.01, 0.0, -0.001),
        );
        guarded_on(g, path, params())
    }

    /// A guard with `params` around the fixture on `path`.
    fn guarded_on(g: &HandheldGeometry, path: PlannedPath, params: GuardParams) -> Guarded {
        let law = VirtualFixture::new(g, path, CommandLimits::default(), false);
        Guarded::new(
            Box::new(law),
            params,
            g,
            CommandLimits::default(),
            ToolModel::nominal(g),
            estimator(),
            false,
        )
    }

    /// The base held so that its home burr point sits at world point `p`, tool down.
    fn base_at(g: &HandheldGeometry, p: Vector3<f64>) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let home = handheld::fk(g, &home_q(g)).unwrap();
        Isometry3::from_parts(Translation3::from(p - rot * home), rot)
    }

    /// Ticks of `c` with the base at `base` (occluded after `occluded_after`), the sliders
    /// following their commands exactly, slider 1 stuck from `stall_after` on.
    fn run_with(
        c: &mut Guarded,
        base: Isometry3<f64>,
        occluded_after: f64,
        stall_after: f64,
        ticks: usize,
    ) -> Vec<Outputs> {
        let g = HandheldGeometry::paper_optimum();
        let mut enc = home_q(&g);
        (0..ticks)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let frame = k % 50 == 0;
                let out = c.update(&Inputs {
                    t,
                    tracker: frame.then_some(TrackerMeasurement {
                        t_measured: t,
                        base: (t < occluded_after).then_some(base),
                        bone: Some(Isometry3::identity()),
                    }),
                    encoders: enc,
                    imu: None,
                });
                let stuck = enc.x;
                enc = out.q_cmd;
                if t >= stall_after {
                    enc.x = stuck;
                }
                out
            })
            .collect()
    }

    fn run(
        c: &mut Guarded,
        base: Isometry3<f64>,
        occluded_after: f64,
        ticks: usize,
    ) -> Vec<Outputs> {
        run_with(c, base, occluded_after, f64::INFINITY, ticks)
    }

    #[test]
    fn a_stalled_drive_stops_the_spindle() {
        let g = HandheldGeometry::paper_optimum();
        let mut c = guarded(&g);
        // The hand 3 mm to the side: the fixture moves the sliders; slider 1 sticks at once.
        let base = base_at(&g, Vector3::new(0.0, 0.003, 0.0));
        let out = run_with(&mut c, base, f64::INFINITY, 0.0, 400);
        let stop = out
            .iter()
            .position(|o| !o.spindle_on)
            .expect("the guard engages");
        assert_eq!(out[stop].guard, Some(GuardState::DriveFault));
        assert!(out[stop..].iter().all(|o| !o.spindle_on), "latched");
    }

    #[test]
    fn the_guard_lifts_a_burr_pushed_towards_the_boundary() {
        let g = HandheldGeometry::paper_optimum();
        let mut c = guarded(&g);
        // The hand 3 mm too low: the fixture alone would hold the burr on the path (centre
        // 1 mm deep, lowest point 2.5 mm, 1.5 mm above the boundary); with the margin at
        // 0.5 mm the guard is clear. 5 mm too low, the path itself is fine, too.
        let out = run(
            &mut c,
            base_at(&g, Vector3::new(0.0, 0.0, -0.003)),
            f64::INFINITY,
            600,
        );
        assert_eq!(out.last().unwrap().guard, Some(GuardState::Clear));
        // A path drawn into the margin: the guard lifts the burr to it.
        let path = PlannedPath::segment(
            Point3::new(-0.01, 0.0, -0.0022),
            Point3::new(0.01, 0.0, -0.0022),
        );
        let mut c = guarded_on(&g, path, params());
        let base = base_at(&g, Vector3::new(0.0, 0.0, -0.002));
        let out = run(&mut c, base, f64::INFINITY, 600);
        let last = out.last().unwrap();
        assert_eq!(last.guard, Some(GuardState::Retracting));
        let burr = base * Point3::from(handheld::fk(&g, &last.q_cmd).unwrap());
        let lowest = burr.z - 1.5e-3;
        assert!(
            (lowest - (-0.004 + 5e-4)).abs() < 1e-6,
            "lowest point at {lowest}"
        );
    }

    /// A path drawn 0.1 mm above the boundary: the burr's lowest point 3.9 mm deep, the
    /// boundary at 4 mm.
    fn shallow_path() -> PlannedPath {
        PlannedPath::segment(
            Point3::new(-0.01, 0.0, -0.0024),
            Point3::new(0.01, 0.0, -0.0024),
        )
    }

    #[test]
    fn a_burr_below_half_the_margin_stops_the_spindle_until_it_is_lifted() {
        let g = HandheldGeometry::paper_optimum();
        // The burr starts on a path a quarter of the margin deep ([`shallow_path`]).
        let path = shallow_path();
        let mut c = guarded_on(&g, path.clone(), params());
        let base = base_at(&g, Vector3::new(0.0, 0.0, -0.0024));
        let out = run(&mut c, base, f64::INFINITY, 600);
        let first = out
            .iter()
            .position(|o| o.guard == Some(GuardState::TooDeep))
            .expect("too deep once the first frame is in");
        assert!(!out[first].spindle_on);
        // Lifted to the margin, it cuts again, still held off the boundary.
        let last = out.last().unwrap();
        assert_eq!(last.guard, Some(GuardState::Retracting));
        assert!(last.spindle_on);
        // It restarts only once the burr has been clear for the dwell: the same lift without
        // a dwell restarts it that much earlier.
        let restart =
            |out: &[Outputs]| first + out[first..].iter().position(|o| o.spindle_on).unwrap();
        let mut eager = guarded_on(
            &g,
            path,
            GuardParams {
                restart_dwell_s: 0.0,
                ..params()
            },
        );
        let eager = run(&mut eager, base, f64::INFINITY, 600);
        let (late, early) = (restart(&out), restart(&eager));
        assert!(
            late >= early + 99 && late <= early + 101,
            "restarted at tick {late} with a 0.1 s dwell, {early} without"
        );
    }

    #[test]
    fn a_burr_too_deep_holds_its_command_while_the_hand_moves() {
        let g = HandheldGeometry::paper_optimum();
        // The burr starts on a path a quarter of the margin deep ([`shallow_path`]), and the
        // hand moves sideways at 10 mm/s: the fixture alone would follow it with the sliders.
        let path = shallow_path();
        let mut guard = guarded_on(&g, path.clone(), params());
        let mut law = VirtualFixture::new(&g, path, CommandLimits::default(), false);
        let start = base_at(&g, Vector3::new(0.0, 0.0, -0.0024));
        let mut enc = home_q(&g);
        let mut deep = Vec::new();
        for k in 0..300 {
            let t = k as f64 * 1e-3;
            let base = Translation3::new(0.0, 0.01 * t, 0.0) * start;
            let inputs = Inputs {
                t,
                tracker: (k % 50 == 0).then_some(TrackerMeasurement {
                    t_measured: t,
                    base: Some(base),
                    bone: Some(Isometry3::identity()),
                }),
                encoders: enc,
                imu: None,
            };
            let out = guard.update(&inputs);
            let alone = law.update(&inputs);
            if out.guard == Some(GuardState::TooDeep) {
                deep.push((out.q_cmd, alone.q_cmd));
            }
            enc = out.q_cmd;
        }
        // Too deep from the first frame until the lift has been clear for the dwell (0.1 s);
        // once lifted (the 0.4 mm at the drives' 23.7 mm/s: 17 ms), the command stands still
        // while the law's moves on with the hand.
        assert!(deep.len() > 100, "too deep for {} ticks", deep.len());
        let spread = |v: &mut dyn Iterator<Item = Vector3<f64>>| {
            let first = v.next().unwrap();
            v.map(|q| (q - first).amax()).fold(0.0, f64::max)
        };
        let held = spread(&mut deep[30..].iter().map(|d| d.0));
        let law_moved = spread(&mut deep[30..].iter().map(|d| d.1));
        assert!(held < 1e-9, "the held command moved {held} m");
        assert!(
            law_moved > 2e-4,
            "the law's command moved only {law_moved} m"
        );
    }

    #[test]
    fn lost_tracking_stops_the_spindle_and_holds() {
        let g = HandheldGeometry::paper_optimum();
        let mut c = guarded(&g);
        let base = base_at(&g, Vector3::new(0.0, 0.001, 0.0));
        // The base marker is occluded from 0.3 s on: the last complete frame is at 0.25 s.
        let out = run(&mut c, base, 0.3, 600);
        let stop = out.iter().position(|o| !o.spindle_on).unwrap();
        assert_eq!(out[stop].guard, Some(GuardState::TrackingLost));
        let t_stop = stop as f64 * 1e-3;
        assert!(
            t_stop > 0.25 + 0.1 && t_stop <= 0.25 + 0.1 + 1e-3 + 1e-9,
            "{t_stop}"
        );
        assert!(out[stop..]
            .iter()
            .all(|o| o.q_cmd == out[stop].q_cmd && !o.spindle_on));
    }

    #[test]
    fn views_that_disagree_lower_the_clearance_the_guard_vouches_for() {
        let nan = f64::NAN;
        // Agreeing views: the lowest.
        assert_eq!(vouched(&[1.0e-3, 1.0e-3, 1.2e-3], 0.0), Some(1.0e-3));
        // The tracker's and the IMU's views a millimetre apart: one of them is a millimetre
        // wrong, so the lowest may be too ...
        let v = vouched(&[1.0e-3, 2.0e-3, 2.0e-3], 0.0).unwrap();
        assert!((v - 0.0).abs() < 1e-12, "{v}");
        let v = vouched(&[2.0e-3, 0.5e-3, nan], 0.0).unwrap();
        assert!((v - -1.0e-3).abs() < 1e-12, "{v}");
        // ... less what the tracker's extrapolation explains.
        let v = vouched(&[1.0e-3, 2.0e-3, 2.0e-3], 0.4e-3).unwrap();
        assert!((v - 0.4e-3).abs() < 1e-12, "{v}");
        assert_eq!(vouched(&[1.0e-3, 1.3e-3, nan], 0.4e-3), Some(1.0e-3));
        // The law's view is not independent of the guard's (it is one of their filters):
        // it only lowers the lowest.
        assert_eq!(vouched(&[1.0e-3, nan, 0.4e-3], 0.0), Some(0.4e-3));
        assert_eq!(vouched(&[nan, nan, nan], 0.0), None);
    }
}
