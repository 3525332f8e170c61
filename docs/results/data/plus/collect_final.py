"""Appends the per-trial results of run directories to final_success.csv (beside this script):
one row per trial, `run,trial,final_success,best_success,best_episode,abstract_states`, taken
from each trial's done.json; the run is named by its directory's name
(`<domain>_<variant>__<tag>`). Standard library only:

    python3 docs/results/data/plus/collect_final.py RUN_DIR [RUN_DIR ...]

A run already in the file is refused (delete its rows first); a run with an unfinished trial
(no done.json) is refused too, so the file only ever holds finished runs. paired.py tests the
rows against their domain's `__ref` run.
"""

import json
import pathlib
import sys

sys.dont_write_bytecode = True  # importing run_dirs writes no __pycache__ here

from run_dirs import append, finished_trials  # noqa: E402

OUT = pathlib.Path(__file__).with_name("final_success.csv")
FIELDS = ["final_success", "best_success", "best_episode", "abstract_states"]


def main(dirs):
    rows = []
    for name, k, t in finished_trials(OUT, dirs):
        done = t / "done.json"
        j = json.loads(done.read_text())
        missing = [key for key in FIELDS if key not in j]
        if missing:
            sys.exit(f"{done}: no {', '.join(missing)}; is this a pearl train trial?")
        rows.append([name, k] + [j[key] for key in FIELDS])
    append(OUT, ["run", "trial"] + FIELDS, rows)
    print(f"{len(rows)} rows from {len(dirs)} runs appended to {OUT}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
