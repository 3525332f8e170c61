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

import csv
import os
import pathlib
import subprocess
import sys
import tempfile

sys.dont_write_bytecode = True  # importing evals and loops writes no __pycache__ here

from evals import first_fall, read_curves  # noqa: E402
from loops import endings  # noqa: E402

KINDS = ["held at a wall", "cycle of 2 leaves", "cycle of 3-4 leaves", "cycle of 5+ leaves",
         "pinned", "other"]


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
            out = pathlib.Path(tmp) / f"t{trial}"
            subprocess.run([pearl, "train", "--domain", domain, "--variant", variant,
                            "--preset", preset, "--first-trial", str(trial), "--trials", "1",
                            "--episodes", str(episode), "--out", str(out), "--threads", "1",
                            "--no-plot", "-q"], check=True, stdout=subprocess.DEVNULL)
            tdir = out / f"trial_{trial}"
            with open(tdir / "eval.csv", newline="") as f:
                last = list(csv.DictReader(f))[-1]
            replayed = int(last["episode"]) == episode and float(last["success_rate"]) == success
            trace = out / "trace.csv"
            line = subprocess.run([pearl, "rollout", str(tdir / "policy.bin"), "--trace",
                                   str(trace)], check=True, capture_output=True,
                                  text=True).stdout
            rate = float(line.split("success_rate=")[1].split()[0])
            n, ok, kinds = endings(trace)
            rows.append([trial, episode, f"{best:g}", f"{success:g}", int(replayed),
                         f"{rate:g}", n - ok] + [kinds.get(k, 0) for k in KINDS])
    header = ["trial", "episode", "best_before", "eval_success", "replayed",
              "rollout_success", "rollout_failed"] + [k.replace(" ", "_") for k in KINDS]
    path = pathlib.Path(__file__).with_name("dips.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    print(path.read_text(), end="")


if __name__ == "__main__":
    args = sys.argv[1:] or ["office_flexible__esc_gate_ga0.02", "office", "flexible", "plus"]
    if len(args) != 4:
        sys.exit(__doc__)
    main(*args)
