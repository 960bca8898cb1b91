"""Typed, read-only views of artifacts, returned by :func:`collocate.open_artifact`.

The synthesis view turns the stored result back into numpy functions — y(q), J_g(q), h(q), J_h(q) and
the Newton inverse h⁻¹(θ) — so users can drop the coordinates into their own controllers:

- closed form (method ``symbolic``): the stored expression text, parsed with the whitelist parser and
  lambdified (J_g by symbolic differentiation);
- ``quadrature``: Gauss–Legendre quadrature of the homotopy integral of A(q), the `System` rebuilt
  from the artifact's own config;
- ``model``: the model's own actuation coordinates (e.g. actuator lengths).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable

import numpy as np
import sympy as sp
import yaml

from collocate.theory.coordinate_maps import Coordinates, lambdify_matrix, lambdify_vector, quadrature_coordinates
from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import read_artifact
from collocate.core.expressions import parse_expression
from collocate.stages.check import decode
from collocate.stages.model import system_from_config
from collocate.core.system import System

Array = np.ndarray


def _system(artifact: Artifact) -> System:
    return system_from_config(yaml.safe_load(artifact.config))


@dataclass(frozen=True)
class ModelView:
    """A ``model`` artifact: ``data`` plus the rebuilt :class:`~collocate.core.system.System`."""

    artifact: Artifact

    @cached_property
    def system(self) -> System:
        """The model, rebuilt from the artifact's config."""
        return _system(self.artifact)


@dataclass(frozen=True)
class CheckView:
    """A ``check`` artifact: the verdict and the decoded :class:`~collocate.theory.integrability.CheckResult`."""

    artifact: Artifact

    @property
    def collocated(self) -> bool:
        """Verdict of eq. (4) on every needed column."""
        return bool(self.artifact.data["collocated"])

    @cached_property
    def result(self) -> Any:
        """The check result (failing residuals as text in ``artifact.data``)."""
        return decode(self.artifact.data, self.artifact.system)


def _lambdify(texts: list[str], names: dict[str, sp.Symbol], q: list[sp.Symbol], values: dict[sp.Symbol, float],
              where: str) -> tuple[Callable[[Array], Array], Callable[[Array], Array]]:
    """Numeric f(q) and J_f(q) of stored expression text (parsed with the whitelist)."""
    exprs = [parse_expression(t, names, f"{where}[{i}]") for i, t in enumerate(texts)]
    return lambdify_vector(exprs, q, values), lambdify_matrix(sp.Matrix(exprs).jacobian(q), q, values)


@dataclass(frozen=True)
class SynthesisView:
    """A ``synthesize`` artifact with the coordinates as numpy functions.

    Methods ``y``, ``y_jacobian``, ``h``, ``h_jacobian`` take q of shape (..., n); ``h_inverse(theta,
    q_guess=None)`` solves h(q) = θ by Newton's method (default guess q*).
    """

    artifact: Artifact

    @cached_property
    def system(self) -> System:
        """The model, rebuilt from the artifact's config."""
        return _system(self.artifact)

    @cached_property
    def coordinates(self) -> Coordinates:
        """The numeric coordinates, rebuilt from the stored result."""
        d = self.artifact.data
        system = self.system
        names = {c: sp.Symbol(c) for c in system.coordinates}
        q = [names[c] for c in system.coordinates]
        values = {sp.Symbol(k): float(v) for k, v in d.get("parameters", {}).items()}
        names |= {str(s): s for s in values}
        cols = [int(c) for c in np.atleast_1d(d["y_columns"])]
        if d["method"] == "symbolic":
            y_fn, y_jac_fn = _lambdify(d["y_expressions"], names, q, values, "y_expressions")
        else:
            if d["method"] == "model":
                model_y = system.actuation_coordinates
                assert model_y is not None, "artifact says the model gives y, but the rebuilt model has none"

                def y_fn(x: Array) -> Array:
                    return np.asarray(model_y(x), dtype=float).reshape(-1)[cols]
            else:
                y_fn = quadrature_coordinates(system, cols, int(d["quadrature_nodes"]))

            def y_jac_fn(x: Array) -> Array:
                return np.asarray(system.actuation_matrix(np.asarray(x, float)), dtype=float)[:, cols].T

        theta_u_fn = theta_u_jac_fn = None
        if d.get("theta_u_expressions"):
            theta_u_fn, theta_u_jac_fn = _lambdify(d["theta_u_expressions"], names, q, values, "theta_u_expressions")
        return Coordinates(
            n=system.n,
            n_y=len(cols),
            n_a=len(np.atleast_1d(d["theta_columns"])),
            reference=np.asarray(system.reference, dtype=float),
            scale=np.ptp(np.asarray(system.domain, dtype=float), axis=1),
            y_fn=y_fn,
            y_jac_fn=y_jac_fn,
            theta_u_fn=theta_u_fn,
            theta_u_jac_fn=theta_u_jac_fn,
        )

    def y(self, q: Array) -> Array:
        """Actuation coordinates g(q), shape (..., n_y)."""
        return self.coordinates.y(q)

    def y_jacobian(self, q: Array) -> Array:
        """J_g(q) = Aᵀ(q), shape (..., n_y, n)."""
        return self.coordinates.y_jacobian(q)

    def h(self, q: Array) -> Array:
        """θ = h(q) = (g(q), θ_u(q)), shape (..., n)."""
        return self.coordinates.h(q)

    def h_jacobian(self, q: Array) -> Array:
        """J_h(q), shape (..., n, n)."""
        return self.coordinates.h_jacobian(q)

    def h_inverse(self, theta: Array, q_guess: Array | None = None, **kw: Any) -> Array:
        """q = h⁻¹(θ) by Newton's method from ``q_guess`` (default q*)."""
        return self.coordinates.h_inverse(theta, q_guess, **kw)


_VIEWS = {"model": ModelView, "check": CheckView, "synthesize": SynthesisView}


def view(artifact: Artifact) -> Any:
    """The typed view of an artifact (the artifact itself for stages without a view)."""
    cls = _VIEWS.get(artifact.stage)
    return cls(artifact) if cls else artifact


def open_artifact(path: str | os.PathLike[str]) -> Any:
    """Open any artifact and return its typed view (see :mod:`collocate.stages.views`)."""
    return view(read_artifact(path))
