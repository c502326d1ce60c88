#!/usr/bin/python3
"""ctest case sweep: tools/sweep on a 12-run sweep of tiny runs (0.2 s) through GNU parallel.
Oracles: the CSV holds one row per run with its knobs; repeats of a combination give the same
state hash (determinism) and each run took duration / step steps; a second sweep runs nothing; a
value added runs only its own runs; the Slurm script passes `bash -n` and its task body, run
here for one index, redoes that run to the same state hash; a bad sweep file is one message,
exit 2, and nothing written.
    sweep_test.py SOURCE_DIR SOILBOX_BINARY"""
import csv
import os
import subprocess
import sys
import tempfile

src, soilbox = sys.argv[1], sys.argv[2]
sweep = os.path.join(src, "tools", "sweep")


def run(*args, expect=0):
    p = subprocess.run([sys.executable, sweep, *args], capture_output=True, text=True)
    if p.returncode != expect:
        sys.exit(f"sweep_test: tools/sweep {' '.join(args)}: exit {p.returncode}, expected {expect}\n"
                 f"{p.stdout}{p.stderr}")
    return p.stdout + p.stderr


def check(cond, what):
    if not cond:
        sys.exit(f"sweep_test: {what}")


def rows(out):
    return list(csv.DictReader(open(os.path.join(out, "results.csv"))))


with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "tiny.toml")
    body = f'''name = "tiny"
scene = "{src}/assets/scenes/default.toml"
replay = "{src}/assets/replays/push.keys"
soilbox = "{soilbox}"
duration = 0.2
repeats = 3
[knobs]
"simulation.step" = [0.02, 0.01]
"--fidelity" = ["grid", "fast"]
'''
    open(path, "w").write(body)
    out = os.path.join(tmp, "tiny.out")
    print(run(path, "--jobs", "2"))
    r = rows(out)
    check(len(r) == 12, f"{len(r)} rows, expected 12")
    check(all(x["status"] == "ok" for x in r), "a run failed")
    check({(x["simulation.step"], x["--fidelity"]) for x in r} ==
          {(s, f) for s in ("0.02", "0.01") for f in ("grid", "fast")}, "the knobs' columns")
    for x in r:
        check(int(x["steps"]) == round(0.2 / float(x["simulation.step"])), f"steps of {x['run']}")
        check(x["preset"] == x["--fidelity"], f"preset of {x['run']}")
        twins = {y["state_hash"] for y in r
                 if (y["simulation.step"], y["--fidelity"]) == (x["simulation.step"], x["--fidelity"])}
        check(len(twins) == 1, f"repeats of {x['simulation.step']} {x['--fidelity']} differ: {twins}")
    check(len({x["state_hash"] for x in r}) == 4, "four combinations, four states")

    stamps = {x["run"]: os.stat(os.path.join(out, x["run"], "done.json")).st_mtime_ns for x in r}
    check("0 to run" in run(path), "a second sweep ran runs again")
    check(all(os.stat(os.path.join(out, k, "done.json")).st_mtime_ns == v for k, v in stamps.items()),
          "a done run was redone")
    open(path, "w").write(body.replace("[0.02, 0.01]", "[0.02, 0.01, 0.025]"))
    check("12 already done, 6 to run" in run(path), "a value added: only its runs should run")
    check(len(rows(out)) == 18, "18 rows after a value was added")

    # The Slurm array: syntax, then one task's body run here.
    run(path, "--slurm", "--partition", "cpu", "--time", "00:05:00")
    script = os.path.join(out, "sweep.slurm")
    subprocess.run(["bash", "-n", script], check=True)
    check("#SBATCH --array=0-17" in open(script).read(), "the array spans the 18 runs")
    index = 4
    target = open(os.path.join(out, "runs.txt")).read().split("\n")[index]
    before = [x for x in rows(out) if x["run"] == os.path.basename(target)][0]["state_hash"]
    os.remove(os.path.join(target, "done.json"))
    os.remove(os.path.join(target, "summary.json"))
    subprocess.run(["bash", script], check=True, env=dict(os.environ, SLURM_ARRAY_TASK_ID=str(index)))
    run(path, "--gather")
    after = [x for x in rows(out) if x["run"] == os.path.basename(target)][0]
    check(after["status"] == "ok" and after["state_hash"] == before, "the Slurm task body redid its run")

    # Bad sweep files: one message with the file and line, exit 2, no output folder.
    bad = os.path.join(tmp, "bad.toml")
    open(bad, "w").write(f'scene = "{src}/assets/scenes/default.toml"\nduration = 0.2\nknobz = 1\n')
    msg = run(bad, expect=2)
    check(f"{bad}:3: knobz: unknown key" in msg, f"unknown key message: {msg}")
    open(bad, "w").write(f'soilbox = "{soilbox}"\nduration = 0.2\n[knobs]\n"simulation.stepp" = [0.1]\n')
    msg = run(bad, expect=2)
    check("simulation.stepp" in msg and "soilbox" in msg, f"bad scene key message: {msg}")
    check(not os.path.exists(os.path.join(tmp, "bad.out")), "a refused sweep wrote its folder")
print("sweep_test: ok")
