"""Limits of the model stage and of the sympy workers (issue 7, items 3, 7, 15)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from cli_runner import collocate

# ------------------------------------------------------------------------------ item 7: orphaned workers

_STAGE = textwrap.dedent(
    """
    import sys, time
    from collocate.core import parallel
    if sys.argv[2] == "pipe-only":  # the portable fallback alone: no PR_SET_PDEATHSIG
        parallel._die_with_parent = lambda: None
    def spin(path):
        import os
        with open(path, "w") as f:
            f.write(str(os.getpid()))
        while True:  # a sympy step that never ends
            pass
    parallel.call_with_timeout(spin, (sys.argv[1],), 120.0)
    """
)


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper counts as gone: it uses no CPU)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["pdeathsig", "pipe-only"])
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_worker_dies_with_its_stage(tmp_path, how, sig):
    pidfile = tmp_path / "worker.pid"
    stage = subprocess.Popen([sys.executable, "-c", _STAGE, str(pidfile), how])
    try:
        deadline = time.monotonic() + 30.0
        while not (pidfile.exists() and pidfile.read_text()) and time.monotonic() < deadline:
            time.sleep(0.05)
        worker = int(pidfile.read_text())
        assert _alive(worker)
        os.kill(stage.pid, sig)
        stage.wait(timeout=10)
        deadline = time.monotonic() + 5.0
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(worker), f"worker {worker} outlived its stage ({how}, {sig.name})"
    finally:
        if stage.poll() is None:
            stage.kill()
            stage.wait()
        if pidfile.exists() and pidfile.read_text() and _alive(int(pidfile.read_text())):
            os.kill(int(pidfile.read_text()), signal.SIGKILL)


def test_worker_has_its_own_cpu_limit():
    import resource

    from collocate.core.parallel import WORKER_CPU_MARGIN, call_with_timeout

    call = call_with_timeout(resource.getrlimit, (resource.RLIMIT_CPU,), 3.0)
    assert call.status == "ok"
    soft, _hard = call.value
    assert 0 < soft <= 3.0 + WORKER_CPU_MARGIN + 1


# ------------------------------------------------------------------------------ item 3: the model stage never hangs

_HOSTILE = """\
name: {name}
description: hostile model
coordinates: [x1, x2]
parameters: {{}}
kinetic_energy: "{T}"
potential_energy: "{U}"
actuation_matrix: [["{A}"], ["0"]]
domain: {{x1: [{lo}, {hi}], x2: [-1, 1]}}
reference: {{x1: {ref}, x2: 0.0}}
"""


def user_system(tmp: Path, name: str = "hostile", T: str = "x1_dot**2/2 + x2_dot**2/2", U: str = "0",
                A: str = "1", lo: str = "-1", hi: str = "1", ref: str = "0.0") -> Path:
    conf = tmp / "conf" / "system"
    conf.mkdir(parents=True, exist_ok=True)
    (conf / f"{name}.yaml").write_text(_HOSTILE.format(name=name, T=T, U=U, A=A, lo=lo, hi=hi, ref=ref))
    return tmp / "conf"


def test_fifty_character_kinetic_energy_does_not_hang_the_model_stage(tmp_path):
    conf = user_system(tmp_path, T="(x1 + x2 + 2)**100*x1_dot**2/2 + x2_dot**2/2")
    res = collocate("model", "--config-dir", str(conf), "system=hostile", cwd=tmp_path, timeout=60)
    assert res.returncode == 0, res.stderr


def test_velocity_degree_is_decided_without_expanding():
    import sympy as sp

    from collocate.models.lagrangian import quadratic_form_matrix
    from collocate.core.system import ModelError

    x1, x2, v1, v2 = sp.symbols("x1 x2 x1_dot x2_dot")
    t0 = time.perf_counter()
    K = quadratic_form_matrix((x1 + x2 + 2) ** 400 * v1**2 / 2 + v2**2 / 2, (v1, v2), "kinetic_energy", "f")
    assert time.perf_counter() - t0 < 2.0
    assert K == sp.Matrix([[(x1 + x2 + 2) ** 400, 0], [0, 1]])
    assert quadratic_form_matrix((v1 + x1 * v2) ** 2, (v1, v2), "T", "f") == sp.Matrix([[2, 2 * x1], [2 * x1, 2 * x1**2]])
    for bad, degree in (((x1 + 2) ** 50 * v1**3, "above 2"), (v1**2 + x1, "0"), (v1**2 + (x1 + 1) ** 60 * v2, "1")):
        with pytest.raises(ModelError, match=f"degree {degree}"):
            quadratic_form_matrix(bad, (v1, v2), "kinetic_energy", "f")


def test_a_derivation_that_runs_out_of_time_names_the_field():
    from collocate.models.lagrangian import within_model_budget
    from collocate.core.system import ModelError

    with pytest.raises(ModelError, match=r"^my.yaml: kinetic_energy: too complex"):
        within_model_budget(time.sleep, (5.0,), "my.yaml: kinetic_energy", budget=0.2)


# ------------------------------------------------------------------------------ item 15: one clear line per model error

_BASE = {
    "name": "hostile", "source": "my.yaml", "coordinates": ["x1", "x2"],
    "kinetic_energy": "x1_dot**2/2 + x2_dot**2/2", "potential_energy": "0",
    "actuation_matrix": [["1"], ["0"]], "domain": {"x1": [-1, 1], "x2": [-1, 1]},
}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"actuation_matrix": [["x1/0"], ["0"]]}, r"my.yaml: actuation_matrix\[0\]\[0\]: is infinite or undefined"),
        ({"actuation_matrix": [["2**(pi*10**6)*x1"], ["0"]]}, r"actuation_matrix\[0\]\[0\]: the constant .* too large"),
        ({"actuation_matrix": [["sqrt(-1)"], ["0"]]}, r"actuation_matrix\[0\]\[0\]: the constant I is not real"),
        ({"potential_energy": "1" * 4000 + "*x1**3"}, r"potential_energy: the constant 1{12}…\(4000 digits\)"),
        ({"domain": {"x1": [-1e308, 1e308], "x2": [-1, 1]}, "reference": {"x1": 0, "x2": 0}},
         r"my.yaml: domain.x1 = .* is beyond"),
        ({"potential_energy": "sqrt(x1)", "domain": {"x1": [0, 1], "x2": [-1, 1]}, "reference": {"x1": 0, "x2": 0}},
         r"potential_energy: its gradient ∂U/∂q is not finite at the reference"),
        ({"dissipation": "x1_dot**2/(2*x1)", "domain": {"x1": [0, 1], "x2": [-1, 1]}, "reference": {"x1": 0, "x2": 0}},
         r"dissipation/damping_matrix: the damping matrix is not finite at the reference"),
    ],
)
def test_hostile_model_is_one_clear_line_naming_the_field(change, message):
    from collocate.core.system import ModelError
    from collocate.models.yaml_system import yaml_system

    with pytest.raises(ModelError, match=message) as info:
        yaml_system({**_BASE, **change})
    text = str(info.value)
    assert "\n" not in text and len(text) < 300


def test_cli_division_by_zero_exits_2_in_one_line(tmp_path):
    conf = user_system(tmp_path, A="x1/0")
    res = collocate("check", "--config-dir", str(conf), "system=hostile", cwd=tmp_path, timeout=120)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "actuation_matrix[0][0]: is infinite or undefined" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "KeyError" not in res.stderr
