"""Typed, read-only views of artifacts, returned by :func:`collocate.open_artifact`.

The synthesis view is the one coordinates object (:class:`~collocate.theory.coordinate_maps.Coordinates`:
y(q), J_g(q), h(q), J_h(q) and the Newton inverse h⁻¹(θ)), built from the stored result by the same
:func:`~collocate.theory.coordinate_maps.build_coordinates` as the synthesis, so users can drop the
coordinates into their own controllers:

- closed form (method ``symbolic``): the stored expression text, parsed with the whitelist parser and
  lambdified (J_g by symbolic differentiation);
- ``quadrature``: Gauss–Legendre quadrature of the homotopy integral of A(q), the `System` rebuilt
  from the artifact's own config;
- ``model``: the model's own actuation coordinates (e.g. actuator lengths).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any, Callable, Mapping

import numpy as np
import yaml

from collocate.core.deferred import deferred
from collocate.theory.coordinate_maps import Coordinates, build_coordinates
from collocate.artifacts.schema import Artifact
from collocate.artifacts.schema import read_artifact
from collocate.core.expressions import parse_expression
from collocate.artifacts.codec import from_payload
from collocate.stages.check import check_result
from collocate.stages.synthesize import SynthesisPayload
from collocate.stages.model import system_from_config
from collocate.core.system import System

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)

Array = np.ndarray


def system_of(artifact: Artifact) -> System:
    """The model, rebuilt from an artifact's stored config."""
    return system_from_config(yaml.safe_load(artifact.config))


@dataclass(frozen=True)
class ModelView:
    """A ``model`` artifact: ``data`` plus the rebuilt :class:`~collocate.core.system.System`."""

    artifact: Artifact

    @cached_property
    def system(self) -> System:
        """The model, rebuilt from the artifact's config."""
        return system_of(self.artifact)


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
        return check_result(self.artifact)


def coordinates_of(data: SynthesisPayload, system: System) -> Coordinates:
    """The :class:`~collocate.theory.coordinate_maps.Coordinates` of a ``synthesize`` payload.

    Built by :func:`~collocate.theory.coordinate_maps.build_coordinates`, as the synthesis built them:
    the closed forms are the stored expression text parsed with the whitelist parser (never sympify).
    """
    source = data.theta_u_source
    if data.method != "symbolic" and source != "user":  # no expressions to parse: no symbols (nor sympy)
        return build_coordinates(system, data.method, list(data.y_columns), len(data.theta_columns),
                                 quadrature_nodes=data.quadrature_nodes,
                                 complementary_rows=list(data.unactuated_rows) if source == "complementary" else None)
    names = {c: sp.Symbol(c) for c in system.coordinates}
    q = [names[c] for c in system.coordinates]
    values = {sp.Symbol(k): float(v) for k, v in data.parameters.items()}
    names |= {str(s): s for s in values}

    def parsed(key: str, texts: tuple[str, ...] | None) -> list[sp.Expr]:
        return [parse_expression(t, names, f"{key}[{i}]") for i, t in enumerate(texts or ())]

    return build_coordinates(
        system, data.method, list(data.y_columns), len(data.theta_columns), q=q, parameters=values,
        y_expressions=parsed("y_expressions", data.y_expressions) if data.method == "symbolic" else None,
        quadrature_nodes=data.quadrature_nodes,
        complementary_rows=list(data.unactuated_rows) if source == "complementary" else None,
        theta_u_expressions=parsed("theta_u_expressions", data.theta_u_expressions) if source == "user" else None,
    )


@dataclass(frozen=True, kw_only=True)
class SynthesisView(Coordinates):
    """A ``synthesize`` artifact read back: the one :class:`~collocate.theory.coordinate_maps.Coordinates`
    object (``y``, ``y_jacobian``, ``h``, ``h_jacobian`` on q of shape (..., n); ``h_inverse(theta,
    q_guess=None)`` by Newton's method from q*), with the artifact and the rebuilt model attached.

    Attributes
    ----------
    artifact : Artifact
    system : System
        The model, rebuilt from the artifact's config.
    """

    artifact: Artifact = field(repr=False)
    system: System = field(repr=False)

    @classmethod
    def from_artifact(cls, artifact: Artifact) -> SynthesisView:
        """Rebuild the model from the artifact's config and its coordinates from the payload."""
        system = system_of(artifact)
        coords = coordinates_of(from_payload(SynthesisPayload, artifact.data), system)
        return cls(**{f.name: getattr(coords, f.name) for f in fields(Coordinates)}, artifact=artifact, system=system)


_VIEWS: Mapping[str, Callable[[Artifact], Any]] = {
    "model": ModelView, "check": CheckView, "synthesize": SynthesisView.from_artifact,
}


def view(artifact: Artifact) -> Any:
    """The typed view of an artifact (the artifact itself for stages without a view)."""
    make = _VIEWS.get(artifact.stage)
    return make(artifact) if make else artifact


def open_artifact(path: str | os.PathLike[str]) -> Any:
    """Open any artifact and return its typed view (see :mod:`collocate.stages.views`)."""
    return view(read_artifact(path))
