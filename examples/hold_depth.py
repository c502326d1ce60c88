#!/usr/bin/python3
"""Closed-loop blade control from Python: the dozer drives at half throttle while a controller
written here, not the dozer's own depth hold, works the blade's lift valve (BLADE) so that the
cutting edge stays DEPTH below the ground it reads from the height grid ahead of the blade.

    PYTHONPATH=build/python examples/hold_depth.py [--depth 0.1] [--duration 8] [--scene S.toml]

Each step it reads the dozer's pose and the edge's height (sim.metrics()), samples the current
grid (sim.heights(), a view, no copy) at a point ahead of the blade, past the berm it pushes, and
sets the lift rate in proportion to the edge's height error. It prints the depth the edge held
below the initial ground under it, mean, spread and range over the run once the blade is in the
cut (from 2.5 s), and the excavation's own mean cut depth (metrics column cut_depth_m) over the
same steps.
"""
import argparse
import math
import statistics

import soilbox

# s, the edge's height error closes at error / this. Shorter than the built-in hold's 0.15 s: this
# loop runs once a step (1/60 s), the built-in one in every vehicle substep.
TIME_CONSTANT = 0.05
LOOKAHEAD = 3.0       # m ahead of the edge: beyond the berm a full blade pushes


def ground_at(heights, grid, x, y):
    """The height the grid holds over (x, y): the cell containing it."""
    i = min(max(int(math.floor((x - grid["x0"]) / grid["dx"])), 0), grid["nx"] - 1)
    j = min(max(int(math.floor((y - grid["y0"]) / grid["dx"])), 0), grid["ny"] - 1)
    return float(heights[j, i])


def run(depth=0.1, duration=8.0, scene=None, settle=2.5):
    """Drives and controls; returns the edge's depths below the initial ground, the cut depths
    the excavation reported, per step after `settle` s, and the simulation."""
    sim = soilbox.Simulation(scene)
    grid = sim.grid
    initial = sim.heights().copy()  # the ground before the cut, to measure the depth held
    offset = sim.dozer_settings["blade_forward_offset"]
    lift_speed = sim.dozer_settings["blade_lift_speed"]
    held, cut = [], []
    while sim.time < duration:
        m = sim.metrics()
        c, s = math.cos(m["heading_rad"]), math.sin(m["heading_rad"])
        ex, ey = m["x_m"] + offset * c, m["y_m"] + offset * s
        ground = ground_at(sim.heights(), grid, ex + LOOKAHEAD * c, ey + LOOKAHEAD * s)
        error = (ground - depth) - m["blade_edge_z_m"]  # > 0: the edge is too low, raise it
        rate = max(-1.0, min(1.0, error / (TIME_CONSTANT * lift_speed)))
        sim.set_input(throttle=0.5, blade=rate)
        sim.step()
        if sim.time > settle:
            after = sim.metrics()
            held.append(ground_at(initial, grid, ex, ey) - after["blade_edge_z_m"])
            cut.append(after["cut_depth_m"])
    return held, cut, sim


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--depth", type=float, default=0.1, help="m, the cut to hold")
    ap.add_argument("--duration", type=float, default=8.0, help="s, simulated")
    ap.add_argument("--scene", help="scene TOML (default: the built-in default scene)")
    a = ap.parse_args()
    held, cut, sim = run(a.depth, a.duration, a.scene)
    print(f"target depth {a.depth:.3f} m over {sim.time:.1f} s: the edge held {statistics.mean(held):.4f} m "
          f"below the initial ground (sd {statistics.pstdev(held):.4f} m, {min(held):.4f} to {max(held):.4f} m, "
          f"{len(held)} steps); "
          f"the excavation's mean cut depth {statistics.mean(cut):.4f} m")


if __name__ == "__main__":
    main()
