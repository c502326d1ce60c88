"""The Python module against the command line and the library's own invariants: inputs set from
code drive the dozer exactly as the same inputs in a replay file, the metrics dict is the metrics
CSV's row, the arrays are views of the simulation's memory holding what the outputs write, a
restored state goes on bit for bit, and a controller written in Python holds a cut depth."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import soilbox

ROOT = os.environ.get("SOILBOX_SOURCE_DIR", os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
BINARY = os.environ.get("SOILBOX_BINARY", os.path.join(ROOT, "build", "src", "soilbox"))
DRIVE_KEYS = os.path.join(ROOT, "examples", "drive.keys")
COLUMN = os.path.join(ROOT, "assets", "scenes", "column.toml")
sys.path.insert(0, os.path.join(ROOT, "examples"))


def cli(tmp_path, *args):
    subprocess.run([BINARY, "run", "--quiet", "--threads", "1", *args], check=True, cwd=tmp_path)


def steps_of(sim, seconds):
    return round(seconds / sim.step_size)


def drive_from_code(sim, steps):
    """examples/drive.keys, set from code each step: full throttle, the hold at 0.1 m from 1 s."""
    for _ in range(steps):
        sim.set_input(throttle=1.0, hold=0.1 if sim.time >= 1.0 else None)
        sim.step()


def test_inputs_from_code_drive_as_the_same_replay(tmp_path):
    from_code = soilbox.Simulation()
    from_file = soilbox.Simulation(replay=DRIVE_KEYS)
    n = steps_of(from_code, 2.5)
    drive_from_code(from_code, n)
    from_file.step(n)
    cli(tmp_path, "--replay", DRIVE_KEYS, "--duration", "2.5", "--summary", "s.json")
    summary = json.load(open(tmp_path / "s.json"))
    assert from_code.steps == n == summary["steps"]
    assert from_code.state_hash() == from_file.state_hash() == int(summary["state_hash"], 16)
    # The inputs moved the machine: it drove forward and the hold put the blade into the soil.
    m = from_code.metrics()
    assert m["speed_mps"] > 1.0 and m["blade_force_h_n"] > 1e3 and m["cut_depth_m"] > 0.05


def test_input_over_a_replay_replaces_only_its_axes():
    # drive.keys with the steering taken over: the machine turns left, and the throttle and the
    # blade still follow the replay.
    over = soilbox.Simulation(replay=DRIVE_KEYS)
    plain = soilbox.Simulation(replay=DRIVE_KEYS)
    n = steps_of(over, 2.5)
    over.set_input(steer=0.5)
    over.step(n)
    plain.step(n)
    mo, mp = over.metrics(), plain.metrics()
    assert abs(mp["heading_rad"]) < 0.01 < 0.1 < mo["heading_rad"]
    assert mo["speed_mps"] > 1.0 and mo["cut_depth_m"] > 0.05
    over.clear_input()  # the replay has every axis again: the same inputs as the plain run from here
    over2 = soilbox.Simulation(replay=DRIVE_KEYS)
    over2.restore(over.save())
    over.step(30)
    over2.step(30)
    assert over.state_hash() == over2.state_hash()


def test_the_scenes_own_replay():
    # The built-in scene's replay is the compiled-in copy of assets/replays/push.keys.
    own = soilbox.Simulation(replay="scene")
    named = soilbox.Simulation(replay=os.path.join(ROOT, "assets", "replays", "push.keys"))
    own.step(90)
    named.step(90)
    assert own.state_hash() == named.state_hash()
    assert own.metrics()["speed_mps"] > 0.5  # the push replay drives
    soilbox.Simulation(COLUMN, replay="scene").step()  # a scene without one: no replay


def test_bad_inputs_are_refused():
    sim = soilbox.Simulation()
    for bad in ({"throttle": 1.5}, {"steer": float("nan")}, {"blade": -2.0}, {"hold": 3.0}):
        with pytest.raises(ValueError):
            sim.set_input(**bad)
    with pytest.raises(ValueError):
        soilbox.Simulation(os.path.join(ROOT, "no-such-scene.toml"))
    with pytest.raises(ValueError):
        soilbox.Simulation(fidelity="medium")


def test_metrics_are_the_csv_row(tmp_path):
    sim = soilbox.Simulation(replay=DRIVE_KEYS)
    sim.step(steps_of(sim, 2.5))
    cli(tmp_path, "--replay", DRIVE_KEYS, "--duration", "2.5", "--metrics", "m.csv")
    rows = list(csv.reader(open(tmp_path / "m.csv")))
    header, last = rows[0], rows[-1]
    m = sim.metrics()
    assert list(m) == header
    for name, text in zip(header, last):
        if name.startswith("t_"):
            continue  # wall times of the stages
        # The CSV prints at least 6 significant digits (docs/outputs.md): that is the match.
        assert float(text) == pytest.approx(m[name], rel=1e-6, abs=1e-12), name


def test_heights_are_a_view_of_the_grid_the_terrain_file_holds(tmp_path):
    sim = soilbox.Simulation(replay=DRIVE_KEYS)
    h = sim.heights()
    g = sim.grid
    assert h.shape == (g["ny"], g["nx"]) and h.dtype == np.float64
    assert not h.flags.writeable and not h.flags.owndata
    assert np.shares_memory(h, sim.heights())
    before = h.copy()
    sim.step(steps_of(sim, 2.5))
    assert (h != before).any()  # the same array shows the cut: a view, not a copy
    cli(tmp_path, "--replay", DRIVE_KEYS, "--duration", "2.5", "--terrain-out", "t.asc")
    asc = np.loadtxt(tmp_path / "t.asc", skiprows=6)[::-1]  # the file's first row is the northernmost
    assert asc.shape == h.shape
    np.testing.assert_allclose(h, asc, rtol=0, atol=1e-6)  # the file's 7 decimals


def test_particles_are_views_of_the_dem_state():
    sim = soilbox.Simulation(COLUMN)
    sim.step()
    p = sim.particles()
    n = int(sim.metrics()["particles_alive"])
    assert n > 100
    assert p["position"].shape == (n, 3) and p["velocity"].shape == (n, 3) and p["radius"].shape == (n,)
    assert not p["position"].flags.owndata and not p["position"].flags.writeable
    z = p["position"][:, 2].copy()
    sim.step(10)
    assert (p["position"][:, 2] < z).mean() > 0.5  # the same array: the released column falls
    assert np.all(p["radius"] > 0) and np.all(np.isfinite(p["velocity"]))
    empty = soilbox.Simulation().particles()
    assert empty["position"].shape == (0, 3) and empty["radius"].shape == (0,)


def test_restore_goes_on_bit_for_bit():
    a = soilbox.Simulation(replay=DRIVE_KEYS)
    a.step(60)
    state = a.save()
    assert isinstance(state, bytes)
    a.step(60)
    b = soilbox.Simulation(replay=DRIVE_KEYS)
    b.restore(state)
    assert b.steps == 60
    b.step(60)
    assert b.state_hash() == a.state_hash()
    with pytest.raises(ValueError):
        soilbox.Simulation(COLUMN).restore(state)


def test_a_python_controller_holds_the_cut_depth():
    import hold_depth

    depth = 0.10
    held, cut, sim = hold_depth.run(depth=depth, duration=6.0)
    assert len(held) == steps_of(sim, 6.0 - 2.5)
    mean = sum(held) / len(held)
    # The edge below the initial ground, from 2.5 s (the blade in the cut): the asked depth within
    # 5 mm on average and 1 cm at worst (measured: 0.1002 m, 0.098 to 0.1025 m over 8 s).
    assert mean == pytest.approx(depth, abs=0.005)
    assert max(abs(d - depth) for d in held) < 0.01
    # The excavation's own record agrees: it cut that deep.
    assert sum(cut) / len(cut) == pytest.approx(depth, abs=0.005)
