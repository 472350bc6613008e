"""Time the paper study with output feedback against the full-state study, in one process.

Run: ``.venv/bin/python benchmarks/output_feedback.py [--steps 250] [--repeat 2]``.

Three ratios, each against a reference measured in the same process: the best of
``--repeat`` interleaved repetitions, timed in CPU seconds of this process
(``time.process_time``; BLAS is held to one thread), because on a machine shared with
other jobs the wall time mostly measures the neighbours:

1. one switching closed loop with output feedback (3 sensors, sigma_v = 1e-3: readings,
   noise, the Kalman filter's update every sample) against the same loop with full state:
   the cost of estimation itself;
2. the study's runs (the switching policy and the actuator fixed at each position) with
   output feedback against the same runs with full state;
3. ``report.run_study`` with output feedback, which also runs the full-state switching
   loop that its summary compares with, against ``run_study`` with full state.

Under output feedback the fixed run at 0.5 stops at its first sample (no feasible plan:
the node of phi_1, Remark 1), which makes ratio 2 flatter the output-feedback study;
ratio 1 is the cost of estimation itself.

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
from workbench.errors import SolveError  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402
from workbench.report import run_study  # noqa: E402

SENSORS = (0.2, 0.45, 0.8)


def clock(fn) -> float:
    """CPU seconds of this process spent in ``fn()``."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def study_runs(sc, steps: int, study: Study) -> None:
    """The study's runs without its summary extras; a fixed run without a plan is skipped."""
    simulate(sc, steps, "switching", study=study)
    for p in sc.positions:
        try:
            simulate(sc, steps, "fixed", position=p, study=study)
        except SolveError:
            pass  # under output feedback the node position 0.5 has no plan (Remark 1)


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

    best = {
        k: float("inf") for k in ("loop_fs", "loop_of", "runs_fs", "runs_of", "rs_fs", "rs_of")
    }
    for _ in range(args.repeat):
        pairs = {
            "loop": (
                lambda: simulate(full, args.steps, "switching", study=s_full),
                lambda: simulate(of, args.steps, "switching", study=s_of),
            ),
            "runs": (
                lambda: study_runs(full, args.steps, s_full),
                lambda: study_runs(of, args.steps, s_of),
            ),
            "rs": (lambda: run_study(full, args.steps), lambda: run_study(of, args.steps)),
        }
        for key, (fs, ofb) in pairs.items():
            best[f"{key}_fs"] = min(best[f"{key}_fs"], clock(fs))
            best[f"{key}_of"] = min(best[f"{key}_of"], clock(ofb))

    print(f"paper study, {args.steps} steps; output feedback: sensors {SENSORS}, sigma_v = 1e-3")
    print(f"best of {args.repeat} interleaved repetitions\n")
    rows = [
        ("one switching loop", "loop"),
        ("the study's runs (switching + fixed)", "runs"),
        ("run_study (+ full-state comparison run)", "rs"),
    ]
    print(f"{'CPU seconds':42s} {'full state':>11s} {'output fb':>10s} {'ratio':>7s}")
    for label, key in rows:
        fs, ofb = best[f"{key}_fs"], best[f"{key}_of"]
        print(f"{label:42s} {fs:10.2f}s {ofb:9.2f}s {ofb / fs:7.2f}")
    for key, label in (("loop", "one loop"), ("runs", "study's runs")):
        ratio = best[f"{key}_of"] / best[f"{key}_fs"]
        verdict = "meets" if ratio <= 1.2 else "MISSES"
        print(f"{label}: {verdict} the 1.2x target (ratio {ratio:.2f})")
    ratio = best["rs_of"] / best["rs_fs"]
    verdict = "meets" if ratio <= 1.2 else "misses"
    print(f"with the summary's full-state comparison run: {verdict} it (ratio {ratio:.2f})")


if __name__ == "__main__":
    main()
