"""The falls of a run of greedy_evals.csv, each one replayed: for every falling trial (evals.py's
test) the trial is trained again, with the same preset and seed, up to the evaluation where it
first falls; the replay's last evaluation must equal the committed one. Its policy.bin (the
greedy policy of that evaluation) is then rolled out over 100 episodes with `--trace`, and
loops.py sorts how the failed episodes end. Writes dips.csv beside this script (one row per
falling trial) and prints it; the runs and traces go to a temporary directory.

    PEARL=target/release/pearl python3 docs/results/data/plus/dips.py [RUN DOMAIN VARIANT PRESET]

Default: office_flexible__esc_gate_ga0.02, the Office-flexible plus preset (seeds 0-49).
Standard library only; about 3 s per trial.
"""

import os
import sys
import tempfile

sys.dont_write_bytecode = True  # importing evals, loops and replay writes no __pycache__ here

from evals import first_fall, read_curves  # noqa: E402
from loops import endings  # noqa: E402
from replay import KINDS, is_replay, replay, write_table  # noqa: E402


def main(run, domain, variant, preset):
    pearl = os.environ.get("PEARL", "pearl")
    curve = read_curves()[run]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for trial, c in sorted(curve.items()):
            fall = first_fall(c)
            if fall is None:
                continue
            episode, best, success = fall
            last, trace, rate = replay(pearl, tmp, domain, variant, preset, trial, episode)
            replayed = is_replay(last, episode, success)
            n, ok, kinds = endings(trace)
            rows.append([trial, episode, f"{best:g}", f"{success:g}", int(replayed),
                         f"{rate:g}", n - ok] + [kinds.get(k, 0) for k in KINDS])
    header = ["trial", "episode", "best_before", "eval_success", "replayed",
              "rollout_success", "rollout_failed"] + [k.replace(" ", "_") for k in KINDS]
    write_table("dips.csv", header, rows)


if __name__ == "__main__":
    args = sys.argv[1:] or ["office_flexible__esc_gate_ga0.02", "office", "flexible", "plus"]
    if len(args) != 4:
        sys.exit(__doc__)
    main(*args)
