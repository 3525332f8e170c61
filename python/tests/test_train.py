"""pearl_rs.train: the CLI's run directory, learning Office, the GIL, overrides and errors."""

import threading
import time

import numpy as np
import pytest

import pearl_rs
from conftest import run_pearl


@pytest.fixture(scope="module")
def office_run(tmp_path_factory):
    """One trial of Office with the reference preset (flexible), its full 5 000 episodes."""
    out = tmp_path_factory.mktemp("office") / "run"
    return pearl_rs.train(domain="office", preset="reference", trials=1, first_trial=0,
                          out=out, threads=1, no_plot=True, quiet=True)


def test_train_learns_office_with_the_reference_preset(office_run):
    r = office_run
    assert r.trials.tolist() == [0]
    assert r.final_success.shape == (1,)
    assert r.final_success[0] >= 0.9, r.summary_text
    assert r.eval_episode.shape == (1, 50) and r.eval_episode[0, -1] == 5000
    assert r.episode_return.shape == (1, 5000)
    assert r.eval_success[0, 0] < 0.9  # learned, not given
    assert r.final_success[0] == r.eval_success[0, -1]


def test_run_directory_equals_the_clis(pearl_bin, tmp_path):
    py_out, cli_out = tmp_path / "py", tmp_path / "cli"
    r = pearl_rs.train(domain="transport", variant="uniform", trials=2, first_trial=3, episodes=300,
                       out=py_out, threads=2, no_plot=True, quiet=True, alpha=0.07,
                       compat={"bootstrap": "gamma-k"})
    run_pearl(pearl_bin, "train", "--domain", "transport", "--variant", "uniform", "--trials", "2",
              "--first-trial", "3", "--episodes", "300", "--out", str(cli_out), "--threads", "2",
              "--no-plot", "-q", "--set", "alpha=0.07", "--set", "compat.bootstrap=gamma-k")
    assert (py_out / "config.toml").read_text() == (cli_out / "config.toml").read_text()
    assert "alpha = 0.07" in (py_out / "config.toml").read_text()
    for k in (3, 4):
        for f in ("episodes.csv", "eval.csv", "policy.bin", "model.bin"):
            a = (py_out / f"trial_{k}" / f).read_bytes()
            assert a == (cli_out / f"trial_{k}" / f).read_bytes(), f"trial_{k}/{f}"
    assert r.trials.tolist() == [3, 4]
    assert r.episode_return.shape == (2, 300)
    assert r.out == str(py_out)
    # The arrays are the files' values.
    ev = np.loadtxt(py_out / "trial_4" / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_array_equal(r.eval_success[1], ev[:, 1])


def test_a_baseline_runs_under_the_same_protocol(pearl_bin, tmp_path):
    # algo="mpdqn" is `pearl train --algo mpdqn`, file for file; a dict sets its [mpdqn] table.
    py_out, cli_out = tmp_path / "py", tmp_path / "cli"
    small = dict(hidden=[16], batch_size=8, learning_starts=8)
    r = pearl_rs.train(domain="soccer", algo="mpdqn", trials=2, episodes=40, out=py_out, threads=2,
                       no_plot=True, quiet=True, eval_every=20, mpdqn=small)
    run_pearl(pearl_bin, "train", "--algo", "mpdqn", "--domain", "soccer", "--trials", "2",
              "--episodes", "40", "--out", str(cli_out), "--threads", "2", "--no-plot", "-q",
              "--set", "eval_every=20", "--set", "mpdqn.hidden=[16]", "--set", "mpdqn.batch_size=8",
              "--set", "mpdqn.learning_starts=8")
    assert (py_out / "config.toml").read_text() == (cli_out / "config.toml").read_text()
    assert 'algo = "mpdqn"' in (py_out / "config.toml").read_text()
    for k in (0, 1):
        for f in ("episodes.csv", "eval.csv", "networks.json"):
            a = (py_out / f"trial_{k}" / f).read_bytes()
            assert a == (cli_out / f"trial_{k}" / f).read_bytes(), f"trial_{k}/{f}"
    assert r.algo == "mpdqn"
    assert r.episode_return.shape == (2, 40) and r.eval_episode.tolist() == [[20, 40], [20, 40]]
    assert r.abstract_states.tolist() == [0, 0]
    with pytest.raises(ValueError, match="algo"):
        pearl_rs.train(domain="soccer", algo="dqn", trials=1, episodes=5, out=tmp_path / "bad",
                       no_plot=True, quiet=True)


def test_to_pandas(office_run):
    pd = pytest.importorskip("pandas")
    df = office_run.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == ["trial", "episode", "success_rate", "mean_return"]
    assert len(df) == 50 and df["episode"].iloc[-1] == 5000
    assert len(office_run.episodes_to_pandas()) == 5000


def test_the_gil_is_released_while_rust_trains(tmp_path):
    done = threading.Event()
    result = {}

    def work():
        result["r"] = pearl_rs.train(domain="office", variant="uniform", trials=1, episodes=1500,
                                     out=tmp_path / "gil", threads=1, no_plot=True, quiet=True)
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    start = time.perf_counter()
    t.start()
    # Python keeps running beside the training: with the GIL held, this loop would stall
    # (ticks ~ 0 until the training ends).
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - start
    assert elapsed > 0.3, "training too short to tell"
    assert ticks > 0.3 * elapsed / 0.002, (ticks, elapsed)
    assert result["r"].trials.tolist() == [0]


def test_bad_arguments_raise_naming_them(tmp_path):
    kw = dict(out=tmp_path / "bad", no_plot=True, quiet=True, episodes=10, trials=1)
    with pytest.raises(ValueError, match="domain"):
        pearl_rs.train(domain="chess", **kw)
    with pytest.raises(ValueError, match="variant"):
        pearl_rs.train(variant="sideways", **kw)
    with pytest.raises(ValueError, match="preset"):
        pearl_rs.train(preset="nope", **kw)
    with pytest.raises(ValueError, match="trials"):
        pearl_rs.train(**{**kw, "trials": 0})
    with pytest.raises(TypeError, match="trials"):
        pearl_rs.train(**{**kw, "trials": "3"})
    with pytest.raises(ValueError, match="episodes"):
        pearl_rs.train(**{**kw, "episodes": -5})
    with pytest.raises(ValueError, match="threads"):
        pearl_rs.train(threads=0, **kw)
    with pytest.raises(ValueError, match="no_such_key"):
        pearl_rs.train(no_such_key=1, **kw)
    with pytest.raises(ValueError, match="alpha"):
        pearl_rs.train(alpha="fast", **kw)
    with pytest.raises(ValueError, match="alpha"):
        pearl_rs.train(alpha=float("nan"), **kw)
    with pytest.raises(TypeError, match="alpha"):
        pearl_rs.train(alpha=object(), **kw)
    with pytest.raises(TypeError, match="out"):
        pearl_rs.train(**{**kw, "out": 3})
    with pytest.raises(ValueError, match="beta"):
        pearl_rs.train(beta="gamma", **kw)
    with pytest.raises(ValueError, match="out"):
        pearl_rs.train(resume=True, **{k: v for k, v in kw.items() if k != "out"})
    with pytest.raises(OSError):
        pearl_rs.train(config=tmp_path / "missing.toml", **kw)
    # A trial already in the directory (the CLI's refusal), then resume keeps it.
    r = pearl_rs.train(**{**kw, "out": tmp_path / "twice"})
    with pytest.raises(ValueError, match="resume"):
        pearl_rs.train(**{**kw, "out": tmp_path / "twice"})
    r2 = pearl_rs.train(resume=True, **{**kw, "out": tmp_path / "twice"})
    np.testing.assert_array_equal(r.episode_return, r2.episode_return)
