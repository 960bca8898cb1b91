"""Shared fixtures: the resolved config of the shipped conf/ tree, composed with hydra's compose API."""

from __future__ import annotations

from typing import Any, Callable

import pytest


def compose(*overrides: str) -> dict[str, Any]:
    """Resolved config (plain dict) for ``overrides``, as the CLI would see it."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from omegaconf import OmegaConf

    with initialize_config_module("collocate.conf", version_base="1.3"):
        cfg = hydra_compose("config", overrides=list(overrides))
    out = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(out, dict)
    return out


@pytest.fixture(scope="session")
def config() -> Callable[..., dict[str, Any]]:
    """``config("system=pcc", ...)`` composes the shipped config with overrides (a pure function: session
    scope, so module-scoped fixtures may use it)."""
    return compose
