"""What greedy.py and stability.py share: the greedy-evaluation curves of greedy_evals.csv
(beside this script) and the "falling" test. Standard library only."""

import collections
import csv
import pathlib


def read_curves():
    """run name -> trial -> [(episode, greedy success)], as greedy_evals.csv holds them."""
    curves = collections.defaultdict(lambda: collections.defaultdict(list))
    with open(pathlib.Path(__file__).with_name("greedy_evals.csv"), newline="") as f:
        for row in csv.DictReader(f):
            curves[row["run"]][int(row["trial"])].append(
                (int(row["episode"]), float(row["success_rate"]))
            )
    return curves


def first_fall(curve):
    """The first evaluation more than 0.3 below the running best after the curve first reached
    0.9, as (episode, running best, success); None when there is none."""
    best, reached = 0.0, False
    for e, s in sorted(curve):
        if reached and s < best - 0.3 - 1e-12:
            return e, best, s
        best = max(best, s)
        reached |= best >= 0.9
    return None


def falls(curve):
    """Whether an evaluation is more than 0.3 below the running best after the curve first
    reached 0.9."""
    return first_fall(curve) is not None
