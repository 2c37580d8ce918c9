"""The Gymnasium environment: Gymnasium's own checker, determinism, the built-in law as the
policy against `run`."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import surgbench
from surgbench.gym import RandomPolicy, ReferencePolicy, rollout


@pytest.mark.parametrize("action", ["offset", "slider"])
def test_check_env_passes(action):
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted", action=action)
    check_env(env.unwrapped, skip_render_check=True)


def test_observation_names_and_spaces():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="lamina_L4_passes")
    names = env.unwrapped.obs_names
    obs, info = env.reset(seed=1)
    assert obs.shape == (len(names),) and env.observation_space.contains(obs)
    # The plan's points are in the observation: Q1, the points between, Q2.
    assert names[-3:] == ["path_q2_x_mm", "path_q2_y_mm", "path_q2_z_mm"]
    assert "path_via0_x_mm" in names
    assert env.unwrapped.control_hz == 1000.0


def _episode(env, policy, seed, steps=None):
    obs, info = env.reset(seed=seed)
    out = [obs.copy()]
    rewards = []
    for _ in range(steps or 10**9):
        obs, r, term, trunc, info = env.step(policy(obs, info))
        out.append(obs.copy())
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


def test_the_same_seed_gives_the_same_rollout():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")
    a = _episode(env, RandomPolicy(env.action_space, seed=7), seed=11, steps=1500)
    b = _episode(env, RandomPolicy(env.action_space, seed=7), seed=11, steps=1500)
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    c = _episode(env, RandomPolicy(env.action_space, seed=7), seed=12, steps=1500)
    assert a[0].tobytes() != c[0].tobytes()


@pytest.mark.parametrize("action, seed, crossing", [("offset", 1, True), ("slider", 1, True), ("offset", 4, False)])
def test_the_built_in_fixture_as_the_policy_is_run(action, seed, crossing):
    # Seed 4 crosses the safety boundary twice (run --json: safety_crossings = 2): the episode
    # runs to its end only without terminate_on_crossing.
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted", action=action,
                         terminate_on_crossing=crossing)
    total, steps, info = rollout(env, ReferencePolicy(), seed=seed)
    run = surgbench.load("paper_assisted").run(seed=seed, repeats=1)
    assert run["controller"] == "VirtualFixture"
    got, want = info["metrics"]["errors"], run["runs"][0]["errors"]
    # Offsets of zero send the law's commands bit for bit: the same run (measured: 0.0 mm).
    # Slider commands pass through mm and back, which rounds some by an ulp (1e-19 m); the run
    # amplifies that to 6.9e-7 mm in the mean errors of seed 1 (measured), so it is held to
    # 5e-6 mm. A policy off by 1e-6 mm moves them by 3.7e-5 mm (measured, offset mode).
    bound = 1e-9 if action == "offset" else 5e-6
    for k in ("depth_mm", "horizontal_mm", "combined_mm", "max_combined_mm"):
        assert abs(got[k] - want[k]) <= bound, (k, got[k], want[k])
    assert got["samples"] == want["samples"]
    assert info["metrics"]["safety_crossings"] == run["runs"][0]["safety_crossings"]
    # 10 s at 1 kHz, the positioning phase before it.
    assert steps >= 10_000
    # The reward is minus the error the metrics average (the on-path samples are most of it).
    assert -total / 10_000 == pytest.approx(want["combined_mm"], rel=0.1)


def test_a_crossing_terminates_the_episode():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")
    total, steps, info = rollout(env, ReferencePolicy(), seed=4)
    assert info["metrics"]["safety_crossings"] == 1 and info["clearance_mm"] < 0
    assert steps < 10_000
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(3))


def test_a_random_policy_grinds_worse_than_the_fixture():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")
    fixture = rollout(env, ReferencePolicy(), seed=5)[2]["metrics"]["errors"]["combined_mm"]
    random = rollout(env, RandomPolicy(env.action_space, seed=5), seed=5)[2]["metrics"]["errors"]["combined_mm"]
    assert random > 1.2 * fixture, (random, fixture)


def test_bad_settings_raise_value_error():
    with pytest.raises(ValueError, match="action"):
        gymnasium.make("surgbench/Grinding-v0", action="torque")
    with pytest.raises(ValueError, match="max_offset_mm"):
        gymnasium.make("surgbench/Grinding-v0", max_offset_mm=-1.0)
    with pytest.raises(ValueError, match="teleoperation"):
        gymnasium.make("surgbench/Grinding-v0", scenario="teleop_haptic")
    with pytest.raises(ValueError, match="tracker.rate_hz"):
        gymnasium.make("surgbench/Grinding-v0", overrides={"tracker.rate_hz": 0})


def test_the_environment_runs_on_the_rapier_backend_too():
    # The rapier backend's episode with the built-in fixture is its run (offset mode: exact),
    # and stays within tests/backends.rs's agreement of the reduced default's run.
    o = {"physics.solver": "rapier"}
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted", overrides=o)
    info = rollout(env, ReferencePolicy(), seed=1)[2]
    rapier = surgbench.load("paper_assisted", o).run(seed=1, repeats=1)["runs"][0]["errors"]
    reduced = surgbench.load("paper_assisted").run(seed=1, repeats=1)["runs"][0]["errors"]
    assert abs(info["metrics"]["errors"]["combined_mm"] - rapier["combined_mm"]) <= 1e-9
    assert rapier["combined_mm"] != reduced["combined_mm"]
    assert abs(rapier["combined_mm"] - reduced["combined_mm"]) <= 0.08  # its per-seed bound


def test_a_divergence_terminates_the_episode_and_says_why():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted", _inject_nan_at_step=500)
    total, steps, info = rollout(env, ReferencePolicy(), seed=1)
    assert steps <= 501 and "diverged at step 500" in info["diverged"]
    assert "metrics" not in info  # a diverged run is never reported as a result


def test_a_non_finite_action_is_refused():
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")
    env.reset(seed=1)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    env.step(np.zeros(3))  # the tick is still pending: the episode goes on
