"""The bench's models in the tools researchers cross-check with (issue 14): Pinocchio (`pin`),
yourdfpy, MuJoCo, and colcon for the ROS 2 package.

Run by tests/interop.rs in the virtual environment `.ci/python-venv.sh` makes from
tests/interop/requirements.txt (target/interop-venv); by hand: `bash tests/interop/run.sh`.

What it checks (each check prints one line; any failure exits 1):

* every shipped model loads: the URDFs in Pinocchio (model and collision geometry, meshes
  resolved, `package://` through `package_dirs`) and yourdfpy (meshes loaded), the MJCF files in
  MuJoCo, the SRDFs' home pose in Pinocchio (`loadReferenceConfigurations`), inside the limits;
  the ROS 2 package in `colcon list` as an ament_cmake package;
* forward kinematics at 200 random configurations of each robot against the bench's closed
  forms (`surgbench model fk-samples`): H's burr centre, M's seven D-H frames; within 1e-6 mm
  (and 1e-9 rad) in every tool, on every file written at full precision; and every loop
  closure's two frames together within the same bound;
* MuJoCo: the total mass equals the URDF's; no contact at the home pose; after settling under
  gravity (H's sliders held by its position servos at mid-stroke, M held at home by a PD law on
  its motors) every loop residual under 1 µm, and H's burr within 1 µm of the closed form at the
  sliders' settled positions.

Usage: python tests/interop/check.py --bench target/release/surgbench [--root .]
"""

import argparse
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

SURG = "{urn:surgbench:urdf:1}"
FK_TOL_M = 1e-9  # 1e-6 mm
ROT_TOL = 1e-9
LOOP_SETTLED_TOL_M = 1e-6

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def pose(el):
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*rpy)
    t[:3, 3] = xyz
    return t


def extension(urdf):
    """The file's loop joints (name, parent, child, 4×4 origins) and total mass."""
    root = ET.parse(urdf).getroot()
    loops = [
        (
            lj.get("name"),
            lj.get("parent"),
            lj.get("child"),
            pose(lj.find("origin_parent")),
            pose(lj.find("origin_child")),
        )
        for lj in root.findall(f"{SURG}loop_joint")
    ]
    mass = sum(float(m.get("value")) for m in root.iter("mass"))
    return loops, mass


def rot_angle(a, b):
    """The angle of the rotation between a and b (atan2 of its sine and cosine: acos alone
    loses half the digits near 0)."""
    r = a.T @ b
    s = np.linalg.norm([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2
    c = (np.trace(r) - 1) / 2
    return math.atan2(s, c)


# ---- the tools' forward kinematics: link name -> 4×4 pose in the root link's frame ----


class PinFk:
    def __init__(self, urdf, package_dirs):
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.geom = pin.buildGeomFromUrdf(
            self.model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(d) for d in package_dirs]
        )

    def poses(self, positions, balls):
        pin, m = self.pin, self.model
        q = pin.neutral(m)
        for j in range(1, m.njoints):
            name = m.names[j]
            i = m.joints[j].idx_q
            if m.joints[j].nq == 7:  # a floating joint: translation 0, the ball's rotation
                w, x, y, z = balls.get(name, [1, 0, 0, 0])
                q[i : i + 7] = [0, 0, 0, x, y, z, w]
            elif m.joints[j].nq == 1:
                q[i] = positions.get(name, 0.0)
        pin.framesForwardKinematics(m, self.data, q)
        out = {}
        for f in m.frames:
            if f.type == pin.FrameType.BODY:
                out[f.name] = self.data.oMf[m.getFrameId(f.name)].homogeneous
        return out


class YourdfpyFk:
    def __init__(self, urdf):
        import yourdfpy

        self.u = yourdfpy.URDF.load(str(urdf), load_meshes=True, build_collision_scene_graph=True,
                                    load_collision_meshes=True)
        self.root = self.u.base_link

    def poses(self, positions, balls):
        cfg = {j: positions.get(j, 0.0) for j in self.u.actuated_joint_names}
        self.u.update_cfg(cfg)
        return {l: self.u.get_transform(l, self.root) for l in self.u.link_map}


def mujoco_poses(model, data, mujoco, base="base"):
    mujoco.mj_kinematics(model, data)
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base)
    tb = np.eye(4)
    tb[:3, :3] = data.xmat[b].reshape(3, 3)
    tb[:3, 3] = data.xpos[b]
    inv = np.linalg.inv(tb)
    out = {}
    for i in range(1, model.nbody):
        t = np.eye(4)
        t[:3, :3] = data.xmat[i].reshape(3, 3)
        t[:3, 3] = data.xpos[i]
        out[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)] = inv @ t
    return out


def mujoco_set(model, data, mujoco, positions, balls):
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        a = model.jnt_qposadr[j]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            data.qpos[a : a + 4] = balls[name]
        else:
            data.qpos[a] = positions.get(name, 0.0)


def loop_residual(poses, loops):
    worst = 0.0
    for _, parent, child, op, oc in loops:
        a = poses[parent] @ op
        b = poses[child] @ oc
        worst = max(worst, float(np.linalg.norm(a[:3, 3] - b[:3, 3])))
    return worst


def mujoco_loop_residual(model, data):
    worst = 0.0
    for i in range(model.neq):
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        p1 = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ model.eq_data[i, 0:3]
        p2 = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ model.eq_data[i, 3:6]
        worst = max(worst, float(np.linalg.norm(p1 - p2)))
    return worst


def fk_errors(poses_of, samples, robot, loops, positions_key):
    """Largest position error (m), rotation error (rad) and loop residual (m) over the samples."""
    ep = er = el = 0.0
    for s in samples:
        positions = dict(s["positions"])
        positions.update(s.get(positions_key, {}))
        poses = poses_of(positions, s.get("balls", {}))
        if robot == "handheld":
            burr = poses["burr"]
            ep = max(ep, float(np.linalg.norm(burr[:3, 3] - np.array(s["expected"]["burr"]))))
            er = max(er, rot_angle(burr[:3, :3], np.eye(3)))
        else:
            for link, e in s["expected"].items():
                t = poses[link]
                ep = max(ep, float(np.linalg.norm(t[:3, 3] - np.array(e["p"]))))
                er = max(er, rot_angle(t[:3, :3], np.array(e["R"])))
        if loops:
            el = max(el, loop_residual(poses, loops))
    return ep, er, el


def report_fk(tool, file, robot, errs):
    ep, er, el = errs
    check(
        ep < FK_TOL_M and er < ROT_TOL and el < FK_TOL_M,
        f"{tool} FK {file}: {robot} vs closed form, worst {ep * 1e3:.2e} mm, {er:.1e} rad; loops {el * 1e3:.2e} mm",
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", required=True, help="the surgbench binary")
    ap.add_argument("--root", default=".", help="the repository")
    ap.add_argument("--count", type=int, default=200)
    a = ap.parse_args()
    root = Path(a.root).resolve()
    models = root / "models"
    pkg = models / "ros2" / "surgbench_description"
    import mujoco
    import pinocchio as pin
    import yourdfpy

    print(f"tools: pinocchio {pin.__version__}, mujoco {mujoco.__version__}, yourdfpy {yourdfpy.__version__}")

    samples = {}
    for robot in ("handheld", "master"):
        out = subprocess.run(
            [a.bench, "model", "fk-samples", robot, "--count", str(a.count), "--seed", "1"],
            check=True, capture_output=True, text=True,
        )
        samples[robot] = json.loads(out.stdout)["samples"]
        check(len(samples[robot]) == a.count, f"{a.count} closed-form samples of {robot}")

    # --- URDFs: Pinocchio and yourdfpy ---
    urdfs = [
        # (file, robot whose closed form it is checked against, H's ball form)
        (models / "handheld" / "handheld.urdf", "handheld", "floating"),
        (models / "handheld" / "handheld_geared_6.urdf", None, "floating"),
        (models / "master" / "master.urdf", "master", None),
        (pkg / "urdf" / "handheld.urdf", "handheld", "revolute"),
        (pkg / "urdf" / "master.urdf", "master", None),
    ]
    loaded = {}
    for file, robot, balls in urdfs:
        rel = file.relative_to(root)
        loops, _ = extension(file)
        n_mesh_links = sum(1 for l in ET.parse(file).getroot().findall("link") if l.find("collision") is not None)
        p = PinFk(file, [file.parent, models / "ros2"])
        check(p.geom.ngeoms == n_mesh_links, f"pinocchio loads {rel}: nq {p.model.nq}, {p.geom.ngeoms} collision meshes")
        y = loaded[file] = YourdfpyFk(file)
        nmesh = len(y.u.collision_scene.geometry) if y.u.collision_scene is not None else 0
        check(nmesh == n_mesh_links, f"yourdfpy loads {rel}: {len(y.u.actuated_joint_names)} actuated joints, {nmesh} meshes")
        if robot is None:
            continue
        key = "revolute" if balls == "revolute" else "positions"
        report_fk("pinocchio", rel, robot, fk_errors(p.poses, samples[robot], robot, loops, key))
        if balls != "floating":  # yourdfpy reads a floating joint as fixed
            report_fk("yourdfpy", rel, robot, fk_errors(y.poses, samples[robot], robot, loops, key))
    # The home pose of the SRDF.
    for robot in ("handheld", "master"):
        m = pin.buildModelFromUrdf(str(pkg / "urdf" / f"{robot}.urdf"))
        pin.loadReferenceConfigurations(m, str(pkg / "srdf" / f"{robot}.srdf"), False)
        home = m.referenceConfigurations["home"]
        inside = bool(np.all(home >= m.lowerPositionLimit - 1e-12) and np.all(home <= m.upperPositionLimit + 1e-12))
        check(inside, f"pinocchio reads the home pose of srdf/{robot}.srdf, inside the limits")
        if robot == "master":
            y = loaded[pkg / "urdf" / "master.urdf"]
            check(
                "bar_a_joint" not in y.u.actuated_joint_names and "elbow_plate_joint" not in y.u.actuated_joint_names,
                "yourdfpy reads M's <mimic> joints as driven by j2",
            )

    # --- MJCF: MuJoCo ---
    # The loop closures and masses each MJCF is checked against: the package's URDFs, written
    # at full precision like the MJCF (the bench's own round to 9 decimals, 0.5 nm).
    mjcfs = [
        (models / "handheld" / "handheld.xml", "handheld", pkg / "urdf" / "handheld.urdf"),
        (models / "master" / "master.xml", "master", pkg / "urdf" / "master.urdf"),
        (pkg / "mjcf" / "handheld.xml", "handheld", pkg / "urdf" / "handheld.urdf"),
        (pkg / "mjcf" / "master.xml", "master", pkg / "urdf" / "master.urdf"),
    ]
    for file, robot, urdf in mjcfs:
        rel = file.relative_to(root)
        loops, urdf_mass = extension(urdf)
        m = mujoco.MjModel.from_xml_path(str(file))
        d = mujoco.MjData(m)
        check(True, f"mujoco loads {rel}: nq {m.nq}, {m.neq} loop constraints, {m.nu} actuators")
        mass = float(m.body_mass.sum())
        check(abs(mass - urdf_mass) < 1e-9 * urdf_mass, f"mujoco total mass of {rel}: {mass:.6f} kg, URDF {urdf_mass:.6f} kg")
        mujoco.mj_forward(m, d)
        check(d.ncon == 0, f"mujoco {rel}: {d.ncon} contacts at the home pose")
        check(mujoco_loop_residual(m, d) < FK_TOL_M, f"mujoco {rel}: loops closed at the home pose")

        def poses_of(positions, balls):
            mujoco_set(m, d, mujoco, positions, balls)
            return mujoco_poses(m, d, mujoco)

        report_fk("mujoco", rel, robot, fk_errors(poses_of, samples[robot], robot, loops, "positions"))

        # Settling under gravity.
        mujoco.mj_resetData(m, d)
        steps = int(round(3.0 / m.opt.timestep))
        if robot == "handheld":
            d.ctrl[:] = 0.0125
            for _ in range(steps):
                mujoco.mj_step(m, d)
            q = [d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"slider_{i}_joint")]] for i in (1, 2, 3)]
            out = subprocess.run(
                [a.bench, "model", "fk-samples", "handheld", "--q-mm", *(f"{v * 1e3:.15g}" for v in q)],
                capture_output=True, text=True,
            )
            res = mujoco_loop_residual(m, d)
            check(out.returncode == 0, f"closed form at the settled sliders {out.stderr.strip()}")
            detail = ""
            if out.returncode == 0:
                burr_cf = np.array(json.loads(out.stdout)["samples"][0]["expected"]["burr"])
                burr = mujoco_poses(m, d, mujoco)["burr"][:3, 3]
                err = float(np.linalg.norm(burr - burr_cf))
                detail = f", burr {err * 1e6:.3f} µm from the closed form"
                check(err < LOOP_SETTLED_TOL_M, f"mujoco {rel}: settled burr vs closed form{detail}")
            check(res < LOOP_SETTLED_TOL_M, f"mujoco {rel}: loop residual after 3 s settling {res * 1e6:.4f} µm")
        else:
            # A PD law on the motors (5 Hz, critically damped on each joint's own inertia) with
            # the bias forces compensated: the arm held at home, its loops loaded by gravity.
            home = d.qpos.copy()
            dof = {m.actuator_trnid[k, 0]: k for k in range(m.nu)}
            w = 2 * math.pi * 5.0
            full = np.zeros((m.nv, m.nv))
            for _ in range(steps):
                mujoco.mj_forward(m, d)
                mujoco.mj_fullM(m, d, full)
                for j, k in dof.items():
                    qa, va = m.jnt_qposadr[j], m.jnt_dofadr[j]
                    mii = full[va, va]
                    tau = d.qfrc_bias[va] + mii * w * w * (home[qa] - d.qpos[qa]) - 2 * mii * w * d.qvel[va]
                    lo, hi = m.actuator_ctrlrange[k]
                    d.ctrl[k] = min(hi, max(lo, tau))
                mujoco.mj_step(m, d)
            res = mujoco_loop_residual(m, d)
            check(
                res < LOOP_SETTLED_TOL_M and float(np.abs(d.qvel).max()) < 1e-3,
                f"mujoco {rel}: held at home 3 s, loop residual {res * 1e6:.4f} µm, |qvel| ≤ {np.abs(d.qvel).max():.1e}",
            )

    # --- colcon ---
    out = subprocess.run(
        [str(Path(sys.executable).parent / "colcon"), "--log-base", "/dev/null", "list", "--base-paths", str(models / "ros2")],
        capture_output=True, text=True,
    )
    line = out.stdout.strip()
    check(
        out.returncode == 0 and line.startswith("surgbench_description") and "(ros.ament_cmake)" in line,
        f"colcon list finds the ROS 2 package: {line or out.stderr.strip()}",
    )

    if failures:
        print(f"{len(failures)} interop check(s) failed")
        sys.exit(1)
    print("all interop checks passed")


if __name__ == "__main__":
    main()
