"""MuJoCo peer of the bench's handheld robot (issue 13): the same 3-P[2-SS] delta, read from the
bench's own URDF, stepped at the bench's step, its steps per second printed.

The model is built from models/handheld/handheld.urdf as a user of both tools would:

* the URDF's tree as MJCF bodies: the sliders as slide joints, the floating joints that the
  surgbench extension marks as ball joints as MuJoCo ball joints, fixed joints merged into their
  parent (MuJoCo's own URDF importer would drop the floating joints below the root, issue 14);
* the five `surgbench:loop_joint` ball joints as `connect` equality constraints, as stiff as
  MuJoCo allows at the step (solref 2·dt, solimp 0.99–0.9999: 3 µm of loop error at rest under
  gravity, against 15 µm with the default impedance; about 14 µm at the peaks of the test motion
  below, which is printed as `loop_max_um`; the solver's iterations do not change it, the soft
  constraint's time constant does, and MuJoCo will not go below 2·dt);
* the base welded to the world (the bench's hand holds it; here it is still), the sliders driven
  by position servos, no contact (`contype = conaffinity = 0`), no cutting;
* inertials exactly as the URDF gives them (each merged fixed link's mass kept).

Usage: python benches/peer_mujoco.py URDF [--seconds S] [--dt DT] [--repeats N]
Prints one JSON line: {"steps_per_s": [...], "loop_max_um": ..., "mujoco": "version"}.
"""

import argparse
import json
import math
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np

SURG = "{urn:surgbench:urdf:1}"


def rpy_to_quat(r, p, y):
    """URDF rpy (fixed-axis x, y, z) as a MuJoCo quaternion w, x, y, z."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def origin(el):
    o = el.find("origin") if el is not None else None
    xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return xyz, rpy_to_quat(*rpy)


def fmt(v):
    return " ".join(f"{x:.12g}" for x in v)


def build_mjcf(urdf_path, dt):
    root = ET.parse(urdf_path).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    balls = {s.get("joint") for s in root.findall(f"{SURG}spherical")}
    children = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)

    def inertial(link):
        """The link's inertial in its own frame: (centre of mass, mass, full inertia)."""
        i = link.find("inertial")
        if i is None:
            return ""
        pos, q = origin(i)
        m = float(i.find("mass").get("value"))
        t = i.find("inertia")
        g = {k: float(t.get(k)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        tensor = np.array(
            [
                [g["ixx"], g["ixy"], g["ixz"]],
                [g["ixy"], g["iyy"], g["iyz"]],
                [g["ixz"], g["iyz"], g["izz"]],
            ]
        )
        # MJCF takes a full inertia in the body's axes only: rotate it there.
        w, x, y, z = q
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        tb = r @ tensor @ r.T
        full = [tb[0, 0], tb[1, 1], tb[2, 2], tb[0, 1], tb[0, 2], tb[1, 2]]
        return pos, m, full

    out = []

    def emit_child(j, depth):
        pad = "  " * depth
        c = j.find("child").get("link")
        if j.get("type") == "fixed":
            xyz, q = origin(j)
            out.append(f'{pad}<body name="{c}" pos="{fmt(xyz)}" quat="{fmt(q)}">')
            ine = inertial(links[c])
            if ine:
                out.append(
                    f'{pad}  <inertial pos="{fmt(ine[0])}" mass="{ine[1]:.12g}" fullinertia="{fmt(ine[2])}"/>'
                )
            for g in children.get(c, []):
                emit_child(g, depth + 1)
            out.append(f"{pad}</body>")
            return
        xyz, q = origin(j)
        out.append(f'{pad}<body name="{c}" pos="{fmt(xyz)}" quat="{fmt(q)}">')
        ine = inertial(links[c])
        out.append(
            f'{pad}  <inertial pos="{fmt(ine[0])}" mass="{ine[1]:.12g}" fullinertia="{fmt(ine[2])}"/>'
        )
        name = j.get("name")
        if j.get("type") == "prismatic":
            axis = [float(v) for v in j.find("axis").get("xyz").split()]
            lim = j.find("limit")
            out.append(
                f'{pad}  <joint name="{name}" type="slide" axis="{fmt(axis)}" range="{lim.get("lower")} {lim.get("upper")}" limited="true"/>'
            )
        elif name in balls:
            out.append(f'{pad}  <joint name="{name}" type="ball"/>')
        else:
            raise SystemExit(f"{urdf_path}: joint {name} of type {j.get('type')} is not handled")
        for g in children.get(c, []):
            emit_child(g, depth + 1)
        out.append(f"{pad}</body>")

    base = "base"
    ine = inertial(links[base])
    out.append(f'    <body name="{base}">')
    out.append(
        f'      <inertial pos="{fmt(ine[0])}" mass="{ine[1]:.12g}" fullinertia="{fmt(ine[2])}"/>'
    )
    for j in children.get(base, []):
        emit_child(j, 3)
    out.append("    </body>")

    eq = []
    for lj in root.findall(f"{SURG}loop_joint"):
        p = lj.get("parent")
        c = lj.get("child")
        xyz = [float(v) for v in lj.find("origin_parent").get("xyz").split()]
        eq.append(f'    <connect name="{lj.get("name")}" body1="{p}" body2="{c}" anchor="{fmt(xyz)}" solref="{2 * dt} 1" solimp="0.99 0.9999 0.001"/>')
    act = []
    sliders = [j.get("name") for j in joints if j.get("type") == "prismatic"]
    for s in sliders:
        # A stiff position servo (the bench's drives hold the sliders within micrometres).
        act.append(f'    <position name="{s}_servo" joint="{s}" kp="20000" kv="200"/>')
    xml = f"""<mujoco model="surgbench_handheld_peer">
  <compiler angle="radian"/>
  <option timestep="{dt}" gravity="0 0 -9.81" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <worldbody>
{chr(10).join(out)}
  </worldbody>
  <equality>
{chr(10).join(eq)}
  </equality>
  <actuator>
{chr(10).join(act)}
  </actuator>
</mujoco>
"""
    return xml, sliders, [lj.get("name") for lj in root.findall(f"{SURG}loop_joint")]


def loop_error(model, data, mujoco):
    """Largest distance between the two anchors of any connect constraint, m."""
    worst = 0.0
    for i in range(model.neq):
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        a1 = model.eq_data[i, 0:3]
        a2 = model.eq_data[i, 3:6]
        p1 = data.xpos[b1] + data.xmat[b1].reshape(3, 3) @ a1
        p2 = data.xpos[b2] + data.xmat[b2].reshape(3, 3) @ a2
        worst = max(worst, float(np.linalg.norm(p1 - p2)))
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("urdf")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--print-mjcf", action="store_true")
    a = ap.parse_args()
    import mujoco

    xml, sliders, _ = build_mjcf(a.urdf, a.dt)
    if a.print_mjcf:
        print(xml)
        return
    model = mujoco.MjModel.from_xml_string(xml)
    steps = int(round(a.seconds / a.dt))

    def run(check):
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        worst = 0.0
        t0 = time.perf_counter()
        for k in range(steps):
            t = k * a.dt
            # From q = 0 to mid-stroke over 0.5 s on a cosine ramp (no kink for the servos to
            # jerk at), the three sliders out of phase by 2 mm at 1 Hz on top: the platform
            # moves 2–3 mm.
            ramp = 0.5 - 0.5 * math.cos(math.pi * t / 0.5) if t < 0.5 else 1.0
            for i in range(3):
                data.ctrl[i] = ramp * (0.0125 + 0.002 * math.sin(2 * math.pi * t + 2.0944 * i))
            mujoco.mj_step(model, data)
            if check and k * a.dt > 0.5:
                worst = max(worst, loop_error(model, data, mujoco))
        return steps / (time.perf_counter() - t0), worst

    # Timed runs step in Python, one mj_step per step with the servo commands set before it
    # (a controller in the loop, as in the bench); the loop error is measured in a separate run.
    rates = [run(False)[0] for _ in range(a.repeats)]
    loop_max = run(True)[1]
    print(
        json.dumps(
            {
                "steps_per_s": [round(r) for r in rates],
                "loop_max_um": loop_max * 1e6,
                "mujoco": mujoco.__version__,
                "bodies": model.nbody - 1,
                "dofs": model.nv,
                "equalities": model.neq,
            }
        )
    )


if __name__ == "__main__":
    sys.exit(main())
