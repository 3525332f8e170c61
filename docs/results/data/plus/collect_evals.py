"""Appends the greedy-evaluation curves of run directories to greedy_evals.csv (beside this
script): one row per trial and evaluation, `run,trial,episode,success_rate`, the run named by
its directory's name (`<domain>_<variant>__<tag>`). Standard library only:

    python3 docs/results/data/plus/collect_evals.py RUN_DIR [RUN_DIR ...]

A run already in the file is refused (delete its rows first); a run with unfinished trials is
refused too, so the file only ever holds finished runs.
"""

import csv
import pathlib
import sys

sys.dont_write_bytecode = True  # importing run_dirs writes no __pycache__ here

from run_dirs import append, finished_trials  # noqa: E402

OUT = pathlib.Path(__file__).with_name("greedy_evals.csv")


def main(dirs):
    rows = []
    for name, k, t in finished_trials(OUT, dirs):
        with open(t / "eval.csv", newline="") as f:
            for row in csv.DictReader(f):
                rows.append((name, k, int(row["episode"]), row["success_rate"]))
    append(OUT, ["run", "trial", "episode", "success_rate"], rows)
    print(f"{len(rows)} rows from {len(dirs)} runs appended to {OUT}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
