"""A sweep's shared upstream, computed once in the launching process while the job workers start.

Every job of ``collocate simulate -m controller=p_sati_d,pd_plus_q controller.k_p=1000,2500,5000
hydra/launcher=joblib`` needs the same model, check and synthesis. Without help the first job computes
them while the others wait on the artifact cache's entry locks, after the launcher has started its worker
processes (joblib's loky workers are fresh interpreters: ≈ 1.7 s of imports each, both cores busy). Here a
hydra callback (:class:`SharedUpstream`, added by the command line to every local multirun) forks the
command's process as soon as hydra has composed the sweep's config: the fork computes the stages no swept
key reaches (:func:`collocate.stages.runner.shared_stages`) into the artifact cache
(:func:`collocate.stages.runner.prepare`) while hydra validates the jobs and the workers import, so the jobs
find them there. It changes no result: a job still looks its upstream up by its own key (a job whose
upstream differs computes its own), under the entry's lock (a job that comes first computes it, and the
fork waits and hits), and the entries are the bytes the job would compute. A failure of the fork is
silent: the jobs compute and report everything themselves.
"""

from __future__ import annotations

import copy
import multiprocessing
import sys
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict

from collocate.core.config_files import reject_interpolations
from collocate.stages import runner

#: The launchers whose jobs run on this machine, so that the fork's work is the jobs' own (not a SLURM
#: login node's). ``hydra.runtime.choices['hydra/launcher']``.
LOCAL_LAUNCHERS = ("basic", "joblib", "submitit_local")

#: The override the command line adds to a multirun of stage ``{stage}`` (:func:`callback_override`).
_OVERRIDE = "+hydra.callbacks.collocate_shared_upstream={{_target_:collocate.cli.upstream.SharedUpstream,stage:{stage}}}"


def callback_override(stage: str) -> str:
    """The hydra override that adds :class:`SharedUpstream` for a multirun of ``stage``."""
    return _OVERRIDE.format(stage=stage)


def swept_keys(task_overrides: list[str]) -> list[str]:
    """The keys (or config groups) that the sweep overrides of ``task_overrides`` vary, ``+``/``~`` removed:
    ``["controller=p_sati_d,pd_plus_q", "check.samples=8"]`` → ``["controller"]``."""
    parsed = OverridesParser.create().parse_overrides(list(task_overrides))
    return [o.key_or_group for o in parsed if o.is_sweep_override()]


def job_config(cfg: DictConfig) -> dict[str, Any]:
    """The sweep's composed config as the runner's plain dict, as a job's task makes it of its own (without
    the ``hydra`` node; a system section with an interpolation is refused, ConfigError). The keys the task
    adds or changes besides (``system.source``, ``simulation.workers``) are not stored, so they do not key
    the shared stages' artifacts."""
    task_cfg = copy.deepcopy(cfg)
    with open_dict(task_cfg):
        task_cfg.pop("hydra", None)
    for section in ("system", "actuation"):
        if isinstance(task_cfg.get(section), DictConfig):
            reject_interpolations(OmegaConf.to_container(task_cfg[section], resolve=False), section)
    config = OmegaConf.to_container(task_cfg, resolve=True)
    assert isinstance(config, dict)
    return config


def _prepare(config: dict[str, Any], stages: tuple[str, ...]) -> None:
    """The fork's work: ``stages`` into the cache the config selects (quietly: the jobs print and report)."""
    cache = runner.cache_from_config(config, Path("outputs"))
    if cache is not None:
        runner.prepare(config, stages, cache)


class SharedUpstream(Callback):
    """Hydra callback: on a local multirun of ``stage``, compute the stages every job shares in a fork.

    Parameters
    ----------
    stage : str
        The command's stage (the jobs' target, which they always compute themselves).
    """

    def __init__(self, stage: str) -> None:
        self.stage = stage
        self._process: Any = None

    def __getstate__(self) -> dict[str, Any]:
        # the launcher pickles hydra's context, callbacks included, for its workers: the fork stays here
        return {"stage": self.stage, "_process": None}

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Fork the computation of the shared stages (nothing when there are none or forking is impossible)."""
        try:
            if config.hydra.runtime.choices.get("hydra/launcher") not in LOCAL_LAUNCHERS:
                return
            if "fork" not in multiprocessing.get_all_start_methods():
                return
            plain = job_config(config)
            stages = runner.shared_stages(plain, self.stage, swept_keys(list(config.hydra.overrides.task)))
            if not stages:
                return
        except Exception:  # noqa: BLE001 - an optimisation only: the jobs report any problem themselves
            return
        sys.stdout.flush()  # the fork copies unflushed buffers: flushed first, so nothing is printed twice
        sys.stderr.flush()
        # not daemonic: the check stage forks sympy workers of its own
        self._process = multiprocessing.get_context("fork").Process(target=_prepare, args=(plain, stages))
        self._process.start()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """Reap the fork (long done: the jobs needed what it computed)."""
        if self._process is not None:
            self._process.join()
            self._process = None
