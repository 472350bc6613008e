"""Time the paper study with output feedback against the full-state study, in one process.

Run: ``.venv/bin/python benchmarks/output_feedback.py [--steps 250] [--repeat 2]``.

Three ratios, each against a reference measured in the same process: the best of
``--repeat`` interleaved repetitions, timed in CPU seconds of this process
(``time.process_time``; BLAS is held to one thread), because on a machine shared with
other jobs the wall time mostly measures the neighbours:

1. one switching closed loop with output feedback (3 sensors, sigma_v = 1e-3: readings,
   noise, the Kalman filter's update every sample) against the same loop with full state.
   It is more than the cost of estimation: from a noisy estimate, staying is less often
   provably best, so the policy solves more of its candidates (and it may move
   elsewhere);
2. the study's runs that both studies complete (the switching policy and the actuator
   fixed at each position): under output feedback the fixed run at 0.5 stops at its
   first sample (no feasible plan: the node of phi_1, Remark 1), so that position is
   left out on both sides;
3. ``report.run_study`` (``jobs=1``) with output feedback, which also runs the
   full-state switching loop that its summary compares with and the fair comparison's
   switching runs, against ``run_study`` with full state.

Target (issue 14): the study with output feedback takes at most 1.2x the full-state one.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import workbench as wb  # noqa: E402
from workbench.core.errors import SolveError  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402
from workbench.report import run_study  # noqa: E402

SENSORS = (0.2, 0.45, 0.8)


def clock(fn) -> float:
    """CPU seconds of this process spent in ``fn()``."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def study_runs(sc, steps: int, study: Study) -> dict:
    """CPU seconds of each of the study's runs; None for a fixed run without a plan."""
    seconds = {"switching": clock(lambda: simulate(sc, steps, "switching", study=study))}
    for p in sc.positions:
        try:
            seconds[p] = clock(lambda p=p: simulate(sc, steps, "fixed", position=p, study=study))
        except SolveError:
            seconds[p] = None  # under output feedback the node 0.5 has no plan (Remark 1)
    return seconds


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    full = wb.paper_scenario()
    of = dataclasses.replace(full, sensors=SENSORS, measurement_noise=1e-3)
    s_full, s_of = Study(full), Study(of)
    for sc, st in ((full, s_full), (of, s_of)):  # build and warm everything once
        simulate(sc, 5, "switching", study=st)

    best = {k: float("inf") for k in ("loop_fs", "loop_of", "rs_fs", "rs_of")}
    runs = {"fs": {}, "of": {}}  # best CPU seconds of each run of the study
    for _ in range(args.repeat):
        best["loop_fs"] = min(
            best["loop_fs"], clock(lambda: simulate(full, args.steps, "switching", study=s_full))
        )
        best["loop_of"] = min(
            best["loop_of"], clock(lambda: simulate(of, args.steps, "switching", study=s_of))
        )
        for key, sc, st in (("fs", full, s_full), ("of", of, s_of)):
            for run, sec in study_runs(sc, args.steps, st).items():
                old = runs[key].get(run, float("inf"))
                runs[key][run] = None if sec is None else min(old or float("inf"), sec)
        best["rs_fs"] = min(best["rs_fs"], clock(lambda: run_study(full, args.steps, jobs=1)))
        best["rs_of"] = min(best["rs_of"], clock(lambda: run_study(of, args.steps, jobs=1)))
    both = [r for r in runs["fs"] if runs["of"][r] is not None]
    failed = [r for r in runs["fs"] if runs["of"][r] is None]
    best["common_fs"] = sum(runs["fs"][r] for r in both)
    best["common_of"] = sum(runs["of"][r] for r in both)

    print(f"paper study, {args.steps} steps; output feedback: sensors {SENSORS}, sigma_v = 1e-3")
    print(f"best of {args.repeat} interleaved repetitions\n")
    rows = [
        ("one switching loop", "loop"),
        ("the runs both complete (switching + fixed)", "common"),
        ("run_study (+ full-state comparison run)", "rs"),
    ]
    print(f"{'CPU seconds':44s} {'full state':>11s} {'output fb':>10s} {'ratio':>7s}")
    for label, key in rows:
        fs, ofb = best[f"{key}_fs"], best[f"{key}_of"]
        print(f"{label:44s} {fs:10.2f}s {ofb:9.2f}s {ofb / fs:7.2f}")
    if failed:
        print(f"(fixed at {', '.join(f'{p:g}' for p in failed)}: no plan under output feedback;")
        print(" left out of the second row on both sides, counted in run_study's)")
    for key, label in (("common", "the study's runs"), ("rs", "run_study")):
        ratio = best[f"{key}_of"] / best[f"{key}_fs"]
        verdict = "meets" if ratio <= 1.2 else "MISSES"
        print(f"{label}: {verdict} the 1.2x target (ratio {ratio:.2f})")


if __name__ == "__main__":
    main()
