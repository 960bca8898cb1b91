"""Progress bars (issue 10 item 11): gains and plot draw one, the simulate bar names its controller; none with
COLLOCATE_PROGRESS=0. tqdm writes to stderr; forced on here (off a terminal it turns itself off)."""

from __future__ import annotations

import logging

import pytest

from collocate.core.progress import PROGRESS_ENV, progress_option
from collocate.stages import runner

FAST = ("system=double_well", "controller=pd_plus", "controller.k_d=1.0", "gains.samples=16", "simulation.t_end=2")


def test_progress_option_follows_the_switch(monkeypatch):
    monkeypatch.setenv(PROGRESS_ENV, "0")
    assert progress_option() is False
    monkeypatch.delenv(PROGRESS_ENV)
    assert progress_option() is None


def test_gains_simulate_and_plot_show_progress_naming_the_controller(config, tmp_path, monkeypatch, capsys):
    import collocate.stages.gains as gains
    import collocate.stages.plot as plot
    import collocate.stages.simulate as simulate

    for module in (gains, plot, simulate):
        monkeypatch.setattr(module, "progress_option", lambda: True)
    runner.execute(config(*FAST), "plot", tmp_path, force=True)
    err = capsys.readouterr().err
    assert "gains: survey of α, (22)" in err and "gains: holding inputs, integral rates" in err
    assert "simulate pd_plus:" in err and "simulate pd_plus_q:" in err and "simulate:" not in err
    assert "plot:" in err and "fig" in err


def test_no_bar_when_switched_off(config, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(PROGRESS_ENV, "0")
    runner.execute(config(*FAST), "gains", tmp_path, force=True)
    assert "gains:" not in capsys.readouterr().err


@pytest.mark.parametrize("message, expected", [
    ("Joblib.Parallel(n_jobs=2,backend=loky,prefer=processes,verbose=0,timeout=None) is launching 3 jobs",
     "joblib: launching 3 jobs on n_jobs=2 (loky processes)"),
    ("Launching jobs, sweep output dir : outputs/multirun", "Launching jobs, sweep output dir : outputs/multirun"),
])
def test_the_joblib_line_is_one_short_line(message, expected):
    from collocate.cli.output import JoblibLine

    record = logging.LogRecord("x", logging.INFO, __file__, 1, message, (), None)
    assert JoblibLine().filter(record) and record.getMessage() == expected
