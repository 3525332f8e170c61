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

OUT = pathlib.Path(__file__).with_name("greedy_evals.csv")


def main(dirs):
    have = set()
    if OUT.exists():
        with open(OUT, newline="") as f:
            have = {row["run"] for row in csv.DictReader(f)}
    rows = []
    for d in map(pathlib.Path, dirs):
        name = d.name
        if name in have:
            sys.exit(f"{name}: already in {OUT}; delete its rows to collect it again")
        trials = sorted(
            (int(t.name.split("_")[1]), t) for t in d.glob("trial_*") if t.is_dir()
        )
        if not trials:
            sys.exit(f"{d}: no trial_* directories; pass a run directory of `pearl train`")
        for k, t in trials:
            if not (t / "done.json").exists():
                sys.exit(f"{t}: trial {k} is not finished (no done.json)")
            with open(t / "eval.csv", newline="") as f:
                for row in csv.DictReader(f):
                    rows.append((name, k, int(row["episode"]), row["success_rate"]))
    new = not OUT.exists()
    with open(OUT, "a", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        if new:
            w.writerow(["run", "trial", "episode", "success_rate"])
        w.writerows(rows)
    print(f"{len(rows)} rows from {len(dirs)} runs appended to {OUT}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
