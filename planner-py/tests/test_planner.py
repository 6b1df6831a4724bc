"""Tests of the `needle_planner` Python package against the Rust CLI and the planner's contract.

Run by the README's test command (`scripts/test`) in the virtual environment `scripts/setup`
makes; `NEEDLE_PLAN_BIN` names the `needle-plan` binary to compare with (default: the workspace's
debug build).
"""

import copy
import glob
import json
import math
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

import needle_planner as npl

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
EXAMPLES = os.path.join(REPO, "planner", "examples")


def cli_binary():
    path = os.environ.get("NEEDLE_PLAN_BIN") or os.path.join(
        os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target")), "debug", "needle-plan")
    if not os.path.exists(path):
        pytest.fail(f"needle-plan binary not found at {path} (build it: cargo build -p needle-planner)")
    return path


def good_wounds():
    files = sorted(f for f in glob.glob(os.path.join(EXAMPLES, "*.json"))
                   if not os.path.basename(f).startswith("bad-"))
    assert files, "no example wound in planner/examples"
    return files


def load(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


WOUND = os.path.join(EXAMPLES, "wound.json")

# timing fields differ from run to run; everything else must be equal
TIMING = {"solve_time", "qp_time"}


def strip_timing(value):
    if isinstance(value, dict):
        return {k: strip_timing(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [strip_timing(v) for v in value]
    return value


def assert_close(a, b, path="plan"):
    """Structural equality, floats within 1e-9 (the Python module and the CLI may be built with
    other optimisation levels)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        # pythonize gives fixed-size Rust arrays as tuples, JSON as lists
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} vs {b}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


@pytest.mark.parametrize("path", good_wounds(), ids=os.path.basename)
def test_plan_wound_equals_the_cli(path, tmp_path):
    out = tmp_path / "plan.json"
    subprocess.run([cli_binary(), path, "--out", str(out)], check=True, capture_output=True)
    cli = json.loads(out.read_text())
    plan = npl.plan_wound(path)
    assert_close(strip_timing(plan.to_dict()), strip_timing(cli))
    # the arrays are the same poses as the dict
    for throw, cli_throw in zip(plan.throws, cli["throws"]):
        positions = np.array([p["position"] for p in cli_throw["poses"]])
        np.testing.assert_allclose(throw.positions, positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(throw.poses[:, :3, 3], positions, rtol=0, atol=1e-12)


def test_wound_as_dict_numpy_and_text_give_one_plan():
    wound = load(WOUND)
    as_numpy = copy.deepcopy(wound)
    as_numpy["spline"] = np.array(wound["spline"])
    as_numpy["depth"] = np.float64(wound["depth"])
    as_numpy["entry"]["position"] = np.array(wound["entry"]["position"])
    plans = [npl.plan_wound(wound), npl.plan_wound(as_numpy), npl.plan_wound(json.dumps(wound))]
    ref = strip_timing(plans[0].to_dict())
    for p in plans[1:]:
        assert_close(strip_timing(p.to_dict()), ref)
    plan = plans[0]
    assert len(plan) == len(plan.throws) >= 2
    for t in plan.throws:
        assert t.poses.shape == (t.steps + 1, 4, 4)
        assert t.quaternions.shape == (t.steps + 1, 4)
        np.testing.assert_allclose(np.linalg.norm(t.quaternions, axis=1), 1.0, atol=1e-12)
        rot = t.poses[:, :3, :3]
        np.testing.assert_allclose(rot @ np.transpose(rot, (0, 2, 1)), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9)
        assert t.status == "Converged"
        assert max(t.verify().values()) <= 1e-6
        assert t.stats["iterations"] >= 1


def test_settings_are_applied_and_named():
    plan = npl.plan_wound(WOUND, settings={"steps": 30})
    assert all(t.steps == 30 for t in plan.throws)
    assert npl.default_settings()["steps"] == 20
    with pytest.raises(npl.InvalidSettings) as e:
        npl.plan_wound(WOUND, settings={"stepz": 30})
    assert e.value.field == "stepz" and "steps" in str(e.value)
    with pytest.raises(npl.InvalidSettings) as e:
        npl.plan_wound(WOUND, settings={"steps": 1})
    assert e.value.field == "steps"
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize("mutate, field", [
    (lambda w: w.__setitem__("depth", float("nan")), "depth"),
    (lambda w: w.__setitem__("pitch", -0.003), "pitch"),
    (lambda w: w.__setitem__("spline", [[0.0, 0.0, 0.0]]), "spline"),
    (lambda w: w.pop("width"), "width"),
    (lambda w: w.__setitem__("widht", 0.002), "widht"),
    (lambda w: w["entry"].__setitem__("tangent", [0.0, float("inf"), -1.0]), "entry.tangent"),
    (lambda w: w["spline"][1].__setitem__(2, "high"), "spline[1][2]"),
])
def test_bad_wounds_raise_invalid_input_naming_the_field(mutate, field):
    wound = load(WOUND)
    mutate(wound)
    with pytest.raises(npl.InvalidInput) as e:
        npl.plan_wound(wound)
    assert isinstance(e.value, ValueError)
    assert e.value.field is not None and e.value.field.startswith(field), (e.value.field, str(e.value))
    assert f"`{e.value.field}`" in str(e.value)


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(EXAMPLES, "bad-*.json"))), ids=os.path.basename)
def test_the_planners_bad_examples_are_refused_with_a_field(path):
    with pytest.raises(npl.PlanError) as e:
        npl.plan_wound(path)
    assert isinstance(e.value, (npl.InvalidInput, npl.Infeasible)), type(e.value)
    assert e.value.field, str(e.value)


def test_a_depth_beyond_every_needle_is_proven_infeasible():
    wound = load(WOUND)
    wound["depth"] = 0.2
    with pytest.raises(npl.Infeasible) as e:
        npl.plan_wound(wound)
    assert e.value.field == "depth"
    assert "beyond what any catalogue needle reaches" in str(e.value)


def throw_poses():
    # tissue surface z = 0, outward +z; bite 10 mm along x; needle plane normal -y
    entry = np.eye(4)
    # columns: x = tangent into the tissue, y = towards the centre of curvature, z = plane normal
    entry[:3, :3] = np.column_stack([[0, 0, -1], [1, 0, 0], [0, -1, 0]])
    entry[:3, 3] = [-0.005, 0, 0]
    exit_ = np.eye(4)
    exit_[:3, :3] = np.column_stack([[0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    exit_[:3, 3] = [0.005, 0, 0]
    return entry, exit_


def matrix_to_quat(m):
    # scalar-last quaternion of a rotation matrix (Shepperd, trace branch suffices here)
    r = m[:3, :3]
    w = math.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    if w > 1e-6:
        return np.array([(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w])
    x = math.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2
    return np.array([x, (r[0, 1] + r[1, 0]) / (4 * x), (r[0, 2] + r[2, 0]) / (4 * x), (r[2, 1] - r[1, 2]) / (4 * x)])


def test_plan_throw_matrix_and_quaternion_inputs_agree_and_replan_starts_at_the_measurement():
    entry, exit_ = throw_poses()
    a = npl.plan_throw(entry, exit_, needle={"length": 0.025, "arc_fraction": 0.5})
    b = npl.plan_throw((entry[:3, 3], matrix_to_quat(entry)), (exit_[:3, 3], matrix_to_quat(exit_)),
                       needle={"length": 0.025, "arc_fraction": 0.5})
    np.testing.assert_allclose(a.poses, b.poses, atol=1e-9)
    assert a.status == "Converged" and max(a.verify().values()) <= 1e-6
    assert math.isclose(a.needle["length"], 0.025, rel_tol=1e-12)
    np.testing.assert_allclose(a.positions[0], entry[:3, 3], atol=2e-4)
    np.testing.assert_allclose(a.positions[-1], exit_[:3, 3], atol=2e-4)
    # every pose between entry and exit is below the surface
    assert np.all(a.positions[1:-1, 2] < 0)

    step = a.steps // 2
    measured = a.poses[step].copy()
    measured[:3, 3] += [0.0002, 0.0, -0.0001]
    r = npl.replan_from(a, step, measured)
    np.testing.assert_allclose(r.poses[0], measured, atol=1e-12)
    assert r.start_step == step
    np.testing.assert_allclose(r.positions[-1], exit_[:3, 3], atol=2e-4)
    with pytest.raises(npl.StepOutOfRange) as e:
        npl.replan_from(a, a.steps + 5, measured)
    assert isinstance(e.value, IndexError)


@pytest.mark.parametrize("bad, field", [
    (np.zeros((3, 3)), "entry"),
    (np.full((4, 4), np.nan), "entry"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "entry"),          # not a rotation
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "entry"),         # a reflection
    (([0, 0, 0], [0, 0, 0, 0]), "entry"),              # zero quaternion
])
def test_bad_poses_raise_invalid_input(bad, field):
    _, exit_ = throw_poses()
    with pytest.raises(npl.InvalidInput) as e:
        npl.plan_throw(bad, exit_)
    assert e.value.field == field


def test_bad_needle_and_gamma_options_are_named():
    entry, exit_ = throw_poses()
    with pytest.raises(npl.InvalidInput) as e:
        npl.plan_throw(entry, exit_, needle={"radius": 0.005})
    assert e.value.field == "needle.arc_fraction"
    with pytest.raises(npl.InvalidInput) as e:
        npl.plan_throw(entry, exit_, needle={"radius": 0.005, "arc_fraction": 0.5, "colour": 1})
    assert e.value.field == "needle.colour"
    with pytest.raises(npl.InvalidInput) as e:
        npl.plan_throw(entry, exit_, gamma=float("nan"))
    assert e.value.field == "gamma"


def test_the_gil_is_released_while_planning():
    """While one thread plans, Python code of another thread runs (it could not if the solve
    held the GIL), and two threads planning at once get the sequential answer."""
    wound = load(WOUND)
    reference = strip_timing(npl.plan_wound(wound, settings={"steps": 40}).to_dict())

    ticks = [0]
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks[0] += 1

    results = [None, None]

    def planner(i):
        results[i] = npl.plan_wound(wound, settings={"steps": 40})

    t = threading.Thread(target=ticker)
    t.start()
    try:
        before = ticks[0]
        plan = npl.plan_wound(wound, settings={"steps": 40})  # runs in this thread, GIL released
        during = ticks[0] - before
    finally:
        stop.set()
        t.join()
    assert_close(strip_timing(plan.to_dict()), reference)
    solve = sum(th.stats["solve_time"] for th in plan.throws)
    # the ticker runs millions of times a second when it can; with the GIL held during the solve
    # it would get only the interpreter's switch interval's worth of turns (5 ms) at the ends
    assert during > 1000, f"the other thread ran only {during} times during a {solve * 1e3:.0f} ms solve"

    threads = [threading.Thread(target=planner, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for r in results:
        assert_close(strip_timing(r.to_dict()), reference)


def test_the_four_throw_example_plans_and_plots(tmp_path):
    out = tmp_path / "four_throw.png"
    script = os.path.join(REPO, "planner-py", "examples", "four_throw.py")
    run = subprocess.run([sys.executable, script, str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "4 throws" in run.stdout or "throws=4" in run.stdout, run.stdout
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
