"""Benchmark: model + check + synthesize for each shipped analytic example (issue target: ≤ 3 s wall each,
pcc with 4 bodies ≤ 20 s).

Two figures per system, medians of ``--repeat`` runs: the stages in process (config composed with
hydra's compose API, artifacts written to a temporary folder) and the whole ``collocate synthesize``
command (model + check + synthesize, interpreter start-up and imports included). Also prints the three
slowest functions of one in-process run (cProfile), i.e. what dominates.

Usage: python benchmarks/bench_pipeline.py [--repeat 3] [--systems a,b,...] [--no-cli]

Why the symbolic synthesis integrates along the coordinate axes (measured once, sympy 1.14): the radial
homotopy path gave Piecewise results for Ex. 3 column 1 (0.5 s), an unevaluated Integral after 4.1 s for
Ex. 3 column 2, and 2.3 s + 0.5 s of simplification for Ex. 5; the staircase path takes 0.1–0.3 s for all.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = [
    ("satellite", []),
    ("spring_mechanism", []),
    ("tendon_finger", []),
    ("cartesian_forces", []),
    ("pcc", []),
    ("pcc", ["system.bodies=4"]),
    ("no_closed_form", []),
]


def compose(system: str, overrides: list[str]) -> dict:
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from omegaconf import OmegaConf

    with initialize_config_module("collocate.conf", version_base="1.3"):
        cfg = hydra_compose("config", overrides=[f"system={system}", *overrides])
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def in_process(system: str, overrides: list[str]) -> float:
    from collocate.stages import runner
    from collocate.stages.synthesize import NotCollocated

    config = compose(system, overrides)
    out = Path(tempfile.mkdtemp())
    try:
        t0 = time.perf_counter()
        try:
            runner.execute(config, "synthesize", out, force=True)
        except NotCollocated:  # satellite: model + check is the whole pipeline
            pass
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out)


def cli_wall(system: str, overrides: list[str]) -> float:
    exe = Path(sys.executable).with_name("collocate")
    out = Path(tempfile.mkdtemp())
    try:
        t0 = time.perf_counter()
        subprocess.run(
            [str(exe), "synthesize", f"system={system}", f"output_dir={out}", *overrides],
            check=False,
            capture_output=True,
        )
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out)


def dominant(system: str, overrides: list[str], top: int = 3) -> str:
    prof = cProfile.Profile()
    prof.enable()
    in_process(system, overrides)
    prof.disable()
    buf = io.StringIO()
    stats = pstats.Stats(prof, stream=buf).sort_stats("cumulative")
    rows = []
    for (file, line, func), (_, _, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        if ("collocate" in file or "pipeline" in file) and func not in {"run", "execute", "in_process"}:
            rows.append((ct, f"{Path(file).name}:{func}"))
    rows.sort(reverse=True)
    return ", ".join(f"{name} {ct:.2f}s" for ct, name in rows[:top])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--systems", default="")
    parser.add_argument("--no-cli", action="store_true")
    args = parser.parse_args()
    chosen = set(filter(None, args.systems.split(",")))
    print(f"{'system':<28} {'stages (s)':>11} {'CLI wall (s)':>13}  dominated by")
    for system, overrides in CASES:
        if chosen and system not in chosen:
            continue
        label = system + ("[" + ",".join(overrides) + "]" if overrides else "")
        in_proc = statistics.median(in_process(system, overrides) for _ in range(args.repeat))
        wall = float("nan") if args.no_cli else statistics.median(cli_wall(system, overrides) for _ in range(args.repeat))
        print(f"{label:<28} {in_proc:11.3f} {wall:13.3f}  {dominant(system, overrides)}", flush=True)


if __name__ == "__main__":
    main()
