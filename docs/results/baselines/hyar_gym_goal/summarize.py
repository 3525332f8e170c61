"""Summarise the outputs of `goal_hyar` (baselines/examples/goal_hyar.rs) in this folder.

    python3 docs/results/baselines/hyar_gym_goal/summarize.py

Reads every `seed<N>.txt` here (a finished run: its last line is the final greedy P(goal)) and
writes, beside them:
- `summary.csv`: one row per seed: the warm-up, the VAE's pre-training, the TD3 phase (episodes,
  steps, CPU ms per step), the mean success of the last 10 in-training evaluations, and the final
  greedy evaluation's mean return and P(goal) over its episodes;
- `curve.csv`: the in-training evaluations printed every 10 000 steps (100 greedy episodes each).

Standard library only. A seed file that is not finished is an error naming it.
"""
import csv
import pathlib
import re
import statistics
import sys

HERE = pathlib.Path(__file__).resolve().parent

WARMUP = re.compile(r"warm-up: (\d+) random episodes, (\d+) steps")
PRETRAIN = re.compile(r"VAE pre-training: (\d+) steps, recon_s ([0-9.eE+-]+)")
EVAL = re.compile(r"^\s*(\d+) steps: evaluation over (\d+) episodes: return ([0-9.eE+-]+) success ([0-9.]+)")
PHASE = re.compile(r"TD3 phase took [0-9.]+ s: (\d+) episodes, (\d+) steps, (\d+) TD3 updates, (\d+) VAE steps")
CPU = re.compile(r"CPU time ([0-9.]+) s in all .*TD3 phase ([0-9.]+) s: ([0-9.]+) ms per step")
LAST10 = re.compile(r"Mean success of the last (\d+) in-training evaluations: ([0-9.]+)")
RET = re.compile(r"Ave\. evaluation return = ([0-9.eE+-]+)")
PROB = re.compile(r"Ave\. evaluation prob\. = ([0-9.eE+-]+)")


def parse(path):
    text = path.read_text()

    def one(rx, what):
        m = rx.search(text)
        if not m:
            sys.exit(f"{path}: no {what} line: the run is not finished (or not goal_hyar's output)")
        return m.groups()

    w_eps, w_steps = one(WARMUP, "warm-up")
    v_steps, recon = one(PRETRAIN, "VAE pre-training")
    episodes, steps, updates, vae = one(PHASE, "TD3-phase")
    cpu_all, cpu_td3, ms = one(CPU, "CPU time")
    _, last10 = one(LAST10, "last-evaluations")
    (ret,) = one(RET, "final return")
    (prob,) = one(PROB, "final P(goal)")
    seed = int(path.stem.removeprefix("seed"))
    row = dict(seed=seed, warmup_episodes=w_eps, warmup_steps=w_steps, vae_pretrain_steps=v_steps,
               recon_s=recon, td3_episodes=episodes, td3_steps=steps, td3_updates=updates,
               vae_steps=vae, cpu_s=cpu_all, cpu_ms_per_step=ms, last10_eval_success=last10,
               final_return=ret, final_success=prob)
    curve = [dict(seed=seed, steps=m[1], eval_episodes=m[2], mean_return=m[3], success=m[4])
             for m in (EVAL.match(line) for line in text.splitlines()) if m]
    return row, curve


def main():
    files = sorted(HERE.glob("seed*.txt"), key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    files = [p for p in files if re.fullmatch(r"seed\d+", p.stem)]
    if not files:
        sys.exit(f"no seed<N>.txt in {HERE}")
    rows, curves = [], []
    for p in files:
        r, c = parse(p)
        rows.append(r)
        curves.extend(c)
    with open(HERE / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(HERE / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(curves[0]))
        w.writeheader()
        w.writerows(curves)
    s = [float(r["final_success"]) for r in rows]
    sd = statistics.pstdev(s) if len(s) > 1 else 0.0
    print(f"{len(s)} seeds: final greedy P(goal) {statistics.mean(s):.3f} ± {sd:.3f} (population std)")
    for r in rows:
        print(f"  seed {r['seed']}: {float(r['final_success']):.3f} "
              f"(last 10 in-training evaluations {float(r['last10_eval_success']):.3f}, "
              f"{r['td3_steps']} steps, {float(r['cpu_ms_per_step']):.2f} ms CPU per step)")


if __name__ == "__main__":
    main()
