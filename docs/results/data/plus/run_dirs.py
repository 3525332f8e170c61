"""What collect_evals.py and collect_final.py share: the finished trials of run directories
that are not yet in a CSV file, and appending rows to it. Standard library only."""

import csv
import pathlib
import sys


def finished_trials(out, dirs):
    """Yields (run name, trial index, trial directory) for every trial of `dirs`, in order.

    Exits with a message when a run is already in `out` (by its directory's name), has no
    trial_* directories, or has an unfinished trial (no done.json): nothing is yielded for a
    call that fails, because every run is checked before the first trial is yielded.
    """
    have = set()
    if out.exists():
        with open(out, newline="") as f:
            have = {row["run"] for row in csv.DictReader(f)}
    found = []
    for d in map(pathlib.Path, dirs):
        name = d.name
        if name in have:
            sys.exit(f"{name}: already in {out}; delete its rows to collect it again")
        trials = sorted(
            (int(t.name.split("_")[1]), t) for t in d.glob("trial_*") if t.is_dir()
        )
        if not trials:
            sys.exit(f"{d}: no trial_* directories; pass a run directory of `pearl train`")
        for k, t in trials:
            if not (t / "done.json").exists():
                sys.exit(f"{t}: trial {k} is not finished (no done.json)")
            found.append((name, k, t))
    yield from found


def append(out, header, rows):
    """Appends `rows` to the CSV file `out`, writing `header` first when it is new."""
    new = not out.exists()
    with open(out, "a", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        if new:
            w.writerow(header)
        w.writerows(rows)
