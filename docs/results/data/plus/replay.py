"""What dips.py and lows.py share: replaying one trial up to an evaluation, rolling its policy
out with a trace, and writing a table beside these scripts. Standard library only."""

import csv
import pathlib
import subprocess

# loops.py's kinds of failed ending, in the tables' column order.
KINDS = ["held at a wall", "cycle of 2 leaves", "cycle of 3-4 leaves", "cycle of 5+ leaves",
         "pinned", "other"]


def replay(pearl, tmp, domain, variant, preset, trial, episode, sets=()):
    """Train `trial` of the preset (with `--set` for each of `sets`) for `episode` episodes
    into `tmp`, then roll its policy.bin out over 100 episodes with `--trace`. Returns (the
    last row of its eval.csv, the trace's path, the rollout's success rate)."""
    out = pathlib.Path(tmp) / f"t{trial}"
    sets = [a for kv in sets for a in ("--set", kv)]
    subprocess.run([pearl, "train", "--domain", domain, "--variant", variant,
                    "--preset", preset, *sets, "--first-trial", str(trial), "--trials", "1",
                    "--episodes", str(episode), "--out", str(out), "--threads", "1",
                    "--no-plot", "-q"], check=True, stdout=subprocess.DEVNULL)
    tdir = out / f"trial_{trial}"
    with open(tdir / "eval.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    trace = out / "trace.csv"
    line = subprocess.run([pearl, "rollout", str(tdir / "policy.bin"), "--trace", str(trace)],
                          check=True, capture_output=True, text=True).stdout
    return last, trace, float(line.split("success_rate=")[1].split()[0])


def is_replay(last, episode, success):
    """Whether a replay's last evaluation is the committed one (`episode`, `success`)."""
    return int(last["episode"]) == episode and float(last["success_rate"]) == success


def write_table(name, header, rows):
    """Write `rows` under `header` to the CSV file `name` beside this script, and print it."""
    path = pathlib.Path(__file__).with_name(name)
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    print(path.read_text(), end="")
