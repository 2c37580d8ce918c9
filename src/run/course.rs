//! The planned path in the task frame S, as the operator follows it and the metrics measure
//! against it. The paper's segment lies along X_s from the origin Q₁, so a point's task-frame
//! coordinates are already its position along the path, across it and above it (the paper's
//! metric). A polyline (a laminectomy plan) measures in the local frame of the segment nearest
//! the point ([`PlannedPath::local`]): along is the arc length from Q₁, across and up are
//! relative to that segment, up being Z_s made orthogonal to it.

use controller::fixture::PlannedPath;
use nalgebra::{Isometry3, Point3, Vector3};

/// The planned path in the task frame (m).
#[derive(Clone, Debug)]
pub struct TaskPath {
    path: PlannedPath,
}

impl TaskPath {
    /// The path `bone` (bone frame) in the task frame placed at `task_in_bone`.
    pub fn new(bone: &PlannedPath, task_in_bone: &Isometry3<f64>) -> TaskPath {
        TaskPath {
            path: bone.transformed(&task_in_bone.inverse()),
        }
    }

    /// The path in the task frame.
    pub fn path(&self) -> &PlannedPath {
        &self.path
    }

    /// Whether it is the paper's single segment (the task frame is its local frame).
    pub fn is_segment(&self) -> bool {
        self.path.via.is_empty()
    }

    /// Task-frame point `p` in the path's local frame: (along, across, up) (m).
    pub fn local(&self, p: &Point3<f64>) -> Point3<f64> {
        if self.is_segment() {
            return *p;
        }
        self.path.local(p, &Vector3::z()).unwrap_or(*p)
    }

    /// What an operator watching the burr at `p` (task frame) sees of its deviation from the
    /// path: the across and up parts, in the task frame.
    pub fn deviation(&self, p: &Point3<f64>) -> Vector3<f64> {
        if !self.is_segment() {
            if let Some((l, y, z)) = self.path.local_frame(p, &Vector3::z()) {
                return y * l.y + z * l.z;
            }
        }
        Vector3::new(0.0, p.y, p.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segments_local_frame_is_the_task_frame_and_a_polylines_follows_its_segments() {
        let seg = PlannedPath::segment(Point3::new(0.0, 0.0, 0.0), Point3::new(0.016, 0.0, 0.0));
        let t = TaskPath::new(&seg, &Isometry3::identity());
        let p = Point3::new(0.003, 0.0004, -0.0002);
        assert_eq!(t.local(&p), p);
        assert_eq!(t.deviation(&p), Vector3::new(0.0, 0.0004, -0.0002));
        // Down a 1 mm step over 2 mm, then back: a point 0.1 mm above the ramp's middle.
        let plan = PlannedPath::polyline(&[
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.016, 0.0, 0.0),
            Point3::new(0.018, 0.0, -0.001),
            Point3::new(0.002, 0.0, -0.001),
        ])
        .unwrap();
        let t = TaskPath::new(&plan, &Isometry3::identity());
        let ramp = (0.002f64).hypot(0.001);
        let up = Vector3::new(0.001, 0.0, 0.002) / ramp;
        let q = Point3::new(0.017, 0.0, -0.0005) + up * 1e-4;
        let l = t.local(&q);
        assert!(
            (l - Point3::new(0.016 + ramp / 2.0, 0.0, 1e-4)).norm() < 1e-12,
            "{l}"
        );
        assert!((t.deviation(&q) - up * 1e-4).norm() < 1e-12);
        // On the way back (along −X), across is −Y: a point at +Y is −across.
        let r = Point3::new(0.01, 0.0002, -0.001);
        let l = t.local(&r);
        assert!(
            (l - Point3::new(0.016 + ramp + 0.008, -0.0002, 0.0)).norm() < 1e-12,
            "{l}"
        );
        assert!((t.deviation(&r) - Vector3::new(0.0, 0.0002, 0.0)).norm() < 1e-12);
    }
}
