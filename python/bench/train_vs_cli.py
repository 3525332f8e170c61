"""Wall time of ``pearl_rs.train`` beside ``pearl train`` on the same preset and trials.

    python python/bench/train_vs_cli.py [--pearl PATH] [--domain office] [--trials 2]
        [--threads 1] [--repeats 5]

Each repeat runs the CLI (``pearl train --domain D --trials T --threads N --no-plot -q --out
TMP``) and then ``pearl_rs.train`` with the same arguments, into fresh temporary
directories; the medians and their ratio are printed.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import subprocess
import tempfile
import time

import pearl_rs

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pearl", default=str(REPO / "target" / "release" / "pearl"))
    ap.add_argument("--domain", default="office")
    ap.add_argument("--variant", default=None)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cli, py = [], []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [args.pearl, "train", "--domain", args.domain, "--trials", str(args.trials),
                   "--threads", str(args.threads), "--no-plot", "-q", "--out", f"{tmp}/cli"]
            if args.variant:
                cmd += ["--variant", args.variant]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            pearl_rs.train(domain=args.domain, variant=args.variant, trials=args.trials,
                           threads=args.threads, no_plot=True, quiet=True, out=f"{tmp}/py")
            py.append(time.perf_counter() - t0)
    c, p = statistics.median(cli), statistics.median(py)
    print(f"{args.domain} {args.variant or 'default variant'}, {args.trials} trial(s), {args.threads} thread(s), "
          f"median of {args.repeats}: pearl train {c:.2f} s, pearl_rs.train {p:.2f} s, ratio {p / c:.3f}")


if __name__ == "__main__":
    main()
