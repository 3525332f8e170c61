"""Write wilcoxon.csv: scipy.stats.wilcoxon's statistic and p-value on fixed paired samples.

Run from this directory, with scipy and numpy installed (the committed file was written with
scipy 1.17.1 and numpy 2.4.6, Python 3.11):

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install scipy numpy
    /tmp/venv/bin/python wilcoxon_fixture.py > wilcoxon.csv

Every case calls wilcoxon(x, y, zero_method="wilcox", correction=True,
alternative="two-sided", method="auto"), the test `pearl report` implements
(pearl_host::stats::wilcoxon); `method` records which of scipy's three routes "auto" took
(exact null distribution; an exact permutation test over all 2^n sign flips; the normal
approximation with tie and continuity correction). x and y are written in Python's repr,
which round-trips exactly; the Rust test computes d = x - y itself.
"""
import sys

import numpy as np
import scipy
from scipy.stats import wilcoxon


def route(d):
    """The route scipy 1.17's method="auto" takes (scipy/stats/_wilcoxon.py)."""
    n = len(d)
    nz = np.abs(d[d != 0])
    ties = len(np.unique(nz)) < len(nz)
    if n > 50:
        return "asymptotic"
    if not ties and not (d == 0).any():
        return "exact"
    if n <= 13:
        return "permutation"
    return "asymptotic"


rng = np.random.default_rng(20260)
cases = []


def case(name, x, y):
    cases.append((name, np.asarray(x, dtype=float), np.asarray(y, dtype=float)))


case("n5_no_ties", [1.2, 3.4, 0.5, 2.2, 4.1], [0.3, 1.1, 0.9, 0.2, 1.0])
case("n10_no_ties", rng.normal(0.3, 1, 10), rng.normal(0, 1, 10))
case("n10_all_positive", np.arange(1, 11) * 1.5, np.zeros(10))
case("n1", [2.0], [1.0])
case("n2_no_ties", [2.0, 0.0], [1.0, 2.5])
case("n8_ties", [1, 2, 2, 3, 5, 5, 5, 0.5], [0, 0, 0, 0, 0, 0, 0, 1])
case("n10_zeros", [1, 2, 3, 0, 0, 4, -5, 6, 7, 8], [0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
case("n13_ties_and_zeros", [1, 1, 2, 0, 3, 3, -1, 4, 0, 5, -2, 6, 7], np.zeros(13))
case("n20_ties", np.round(rng.normal(0.2, 1, 20), 1), np.zeros(20))
case("n30_zeros", np.concatenate([rng.normal(0.5, 1, 25), np.zeros(5)]), np.zeros(30))
case("n50_no_ties", rng.normal(0.3, 1, 50), rng.normal(0, 1, 50))
case("n50_strong", rng.normal(2.0, 1, 50), rng.normal(0, 1, 50))
x = np.round(rng.uniform(0, 1, 50), 2)
case("n50_success_rates", x, np.clip(np.round(x + rng.normal(0, 0.1, 50), 2), 0, 1))
case("n60_no_ties", rng.normal(0.2, 1, 60), rng.normal(0, 1, 60))
case("n5_all_zeros", [0.5] * 5, [0.5] * 5)
case("n20_all_zeros", [0.25] * 20, [0.25] * 20)
case("n14_one_nonzero", [0.0] * 13 + [1.0], [0.0] * 14)

w = sys.stdout.write
w(f"# scipy.stats.wilcoxon (scipy {scipy.__version__}, numpy {np.__version__}), "
  "zero_method=\"wilcox\", correction=True, alternative=\"two-sided\", method=\"auto\"\n")
w("# written by pearl-host/tests/data/wilcoxon_fixture.py; x and y are ';'-separated\n")
w("name,route,n,statistic,pvalue,x,y\n")
for name, x, y in cases:
    res = wilcoxon(x, y, zero_method="wilcox", correction=True,
                   alternative="two-sided", method="auto")
    xs = ";".join(repr(float(v)) for v in x)
    ys = ";".join(repr(float(v)) for v in y)
    w(f"{name},{route(x - y)},{len(x)},{float(res.statistic)!r},{float(res.pvalue)!r},{xs},{ys}\n")
