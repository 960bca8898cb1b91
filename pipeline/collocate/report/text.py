"""What the command line prints: stage summaries, ``inspect`` (text and JSON) and ``systems``.

Everything here reads artifacts (or configs) and formats them; nothing computes model quantities.
The JSON form of ``inspect`` is stable (documented in the README): keys are only ever added.
"""

from __future__ import annotations

import base64
import hashlib
import unicodedata
from importlib.resources import files
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from collocate.artifacts.schema import Artifact
from collocate.core.config_files import check_yaml_text, read_yaml_text
from collocate.core.numeric import lambda_min
from collocate.core.config_files import ConfigError
from collocate.models.registry import system_outline
from collocate.report.units import config_input_units, unit_text

JSON_FORMAT_VERSION = 1

# Unicode categories never printed raw: controls (newline, ESC of ANSI sequences, NUL), format
# characters (bidirectional overrides, zero-width), line/paragraph separators, surrogates, private use,
# unassigned.
_UNPRINTABLE = frozenset({"Cc", "Cf", "Zl", "Zp", "Cs", "Co", "Cn"})


def printable(text: object) -> str:
    """``str(text)`` with every control or invisible character written as a Python escape (``\\n``, ``\\x1b``).

    The one helper every printer applies to strings that come from a file or an artifact (names,
    descriptions, expressions, notes, error messages), so that a name such as ``"x\\nFAKE: COLLOCATED"``
    or one with ANSI escapes cannot forge or recolour output lines.
    """
    s = str(text)
    if s.isprintable():
        return s
    return "".join(
        c.encode("unicode_escape").decode("ascii") if unicodedata.category(c) in _UNPRINTABLE else c for c in s
    )


def _printable_tree(x: Any) -> Any:
    """:func:`printable` applied to every string of a nested payload (numbers and arrays of numbers kept)."""
    if isinstance(x, Mapping):
        return {printable(k): _printable_tree(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_printable_tree(v) for v in x]
    if isinstance(x, np.ndarray) and x.dtype.kind in "USO":
        return np.vectorize(lambda v: _printable_tree(v), otypes=[object])(x) if x.size else x
    if isinstance(x, bytes):
        return printable(x.decode("utf-8", "backslashreplace"))
    if isinstance(x, str):
        return printable(x)
    return x


def _fmt(x: Any) -> str:
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.3g}"
    if isinstance(x, np.ndarray):
        return np.array2string(x, precision=4, separator=", ", max_line_width=100)
    return str(x)


def _names(coords: list[str], idx: Any) -> str:
    return ", ".join(coords[int(i)] for i in np.atleast_1d(idx)) or "—"


def _check_lines(d: Mapping[str, Any]) -> list[str]:
    coords = d["coordinates"]
    undecided = [k for k, c in d["columns"].items() if c["decided_by"] == "undecided"]
    verdict = "COLLOCATED" if d["collocated"] else ("NOT COLLOCATED" if not undecided or any(
        not c["integrable"] and c["decided_by"] != "undecided" for c in d["columns"].values()
    ) else "UNDECIDED (not shown collocated)")
    kind = {"fully": "fully actuated", "over": "overactuated", "under": "underactuated"}[d["actuation"]]
    lines = [f"  {kind} (n = {d['n']}, m = {d['m']}): {verdict}"]
    lines.append(f"  {'column':>6}  {'eq. (4)':<10} {'decided by':<10} {'FD asym./tol':>12}  failing pairs")
    for key in sorted(d["columns"], key=int):
        c = d["columns"][key]
        ratio = c.get("numeric", {}).get("worst_ratio")
        pairs = np.asarray(c["failing_pairs"]).reshape(-1, 2)
        residuals = c.get("failing_residuals", [""] * len(pairs))
        failing = "; ".join(
            f"({coords[j]}, {coords[k]}): {res or _fmt(v)}"
            for (j, k), res, v in zip(pairs.tolist(), residuals, c["failing_values"])
        )
        lines.append(
            f"  {int(key) + 1:>6}  {'ok' if c['integrable'] else ('undecided' if c['decided_by'] == 'undecided' else 'FAILS'):<10} {c['decided_by']:<10} "
            f"{_fmt(ratio) if ratio is not None else '—':>12}  {failing or '—'}"
        )
    if any(c.get("numeric", {}).get("worst_ratio") is not None for c in d["columns"].values()):
        lines.append("  FD asym./tol: max over samples and pairs (j, k) of |∂A_ji/∂q_k − ∂A_ki/∂q_j| (finite "
                     "differences) over its tolerance; ≤ 1 passes eq. (4), — not tested numerically")
    r = d["rank"]
    drops = np.asarray(r["deficient"])
    lines.append(
        f"  rank at q*: {r['reference_rank']} (σ_min {_fmt(r['reference_sigma_min'])}); over "
        f"{len(r['sigma_min'])} samples min σ_min = {_fmt(r['min_sigma_min'])} at q = {_fmt(r['argmin_sigma_min'])}"
    )
    if "origin" in r:
        o = r["origin"]
        full = "full rank" if o["rank"] == min(d["n"], d["m"]) else "RANK DROP"
        lines.append(f"  rank at q = 0 (in the domain, never hit by random samples): {o['rank']} ({full}, "
                     f"scaled σ_min/σ_max {_fmt(o['scaled_ratio'])})")
    if drops.size:
        lines.append(f"  rank drops at {drops.size} samples, e.g. q = {_fmt(np.asarray(r['samples'])[drops[0]])}")
    if d["actuation"] == "under":
        lines.append(f"  A_a rows (eq. (9), pivoted QR): {_names(coords, d['actuated_rows'])}; "
                     f"θ_u default: {_names(coords, d['unactuated_rows'])}")
    if d["actuation"] == "over":
        cols = ", ".join(str(int(i) + 1) for i in np.atleast_1d(d["selected_columns"]))
        lines.append(f"  A_a columns (Cor. 1): {cols or '—'}")
    for reason in d.get("reasons", []):
        lines.append(f"  note: {reason}")
    return lines


def _synthesize_lines(d: Mapping[str, Any]) -> list[str]:
    lines = [f"  method: {d['method']}; verified: {'yes' if d['verified'] else 'NO'}"]
    for i, text in enumerate(d.get("y_expressions", [])):
        lines.append(f"  y{i + 1} = {text}")
    for i, text in enumerate(d.get("theta_u_expressions", [])):
        lines.append(f"  θ_u{i + 1} = {text}")
    if "det_J_h" in d:
        lines.append(f"  det J_h = {d['det_J_h']}")
    if d.get("det_J_h_zeros"):
        lines.append(f"  det J_h = 0 where: {'; '.join(d['det_J_h_zeros'])}")
    if "A_o_theta" in d:
        entries = d["A_o_theta"]["entries"]
        lines.append(f"  A_o,θ = A_a⁻¹ A_o (eq. (8)): [{', '.join(entries)}]")
    v = d["verification"]
    exact = v.get("jacobian_exact")
    lines.append(
        f"  J_g = Aᵀ: exact {'yes' if exact else ('no' if exact is not None else 'n/a')}, "
        f"FD residual {_fmt(v['jacobian_residual'])}; J_h^-T A = (I; 0) residual {_fmt(v['power_invariance_residual'])}; "
        f"min |det J_h| {_fmt(v['min_abs_det'])}"
    )
    if "max_condition" in v:  # |det J_h| carries the coordinates' units; the scaled condition number does not
        lines.append(f"  min |det J_h| is not scaled (units of θ over units of q); scaled cond J_h (rows normalised, "
                     f"columns × domain widths) ≤ {_fmt(v['max_condition'])} over the samples: "
                     f"{'finite, J_h nonsingular at every sample' if np.isfinite(v['max_condition']) else 'SINGULAR'}")
    for note in d.get("notes", []):
        lines.append(f"  note: {note}")
    return lines


def _model_lines(d: Mapping[str, Any]) -> list[str]:
    kind = "closed form" if d["has_closed_form"] else "numeric"
    dyn = "with dynamics" if d["has_dynamics"] else "A(q) only"
    return [f"  n = {d['n']}, m = {d['m']} ({kind}, {dyn}); q = ({', '.join(d['coordinates'])})"]


def _input_units(config: Mapping[str, Any], m: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(θ_a units, u units) of the tables (:mod:`collocate.report.units`); blank when the config's units are
    malformed (the plot stage refuses them with the reason: a summary never fails)."""
    try:
        return config_input_units(config, m)
    except ConfigError:
        return ("",) * m, ("",) * m


def _gains_lines(d: Mapping[str, Any], config: Mapping[str, Any]) -> list[str]:
    K_P = np.atleast_2d(d["K_P"])
    lines = [
        f"  α = {_fmt(d['alpha'])} (sup of λ_max(U_au U_uu⁻¹ U_ua − U_aa), {d['alpha_source']}); "
        f"λ_min(K_P) = {_fmt(lambda_min(K_P))}"
        f"{' (auto)' if d['kp_auto'] else ''}, margin {_fmt(d['kp_margin'])}",
        f"  (22) min eig U_uu = {_cond22(d['cond22_min_eig'])}; (21) min eig D = {_fmt(d['cond21_min_eig'])}",
    ]
    lines += [f"  {note}" for note in d.get("notes", []) if str(note).startswith("gains: ")]
    gb = np.atleast_1d(d["gamma_bar"])
    for i, t in enumerate(np.atleast_1d(d["t_start"])):
        lines.append(
            f"  target {i + 1} (t = {_fmt(t)} s, {d['kind'][i]}): spectral abscissa P-satI-D "
            f"{_fmt(np.atleast_1d(d['sati_abscissa'])[i])}, PD+ {_fmt(np.atleast_1d(d['pd_plus_abscissa'])[i])}, "
            f"PD+ in q {_fmt(np.atleast_1d(d['pd_plus_q_abscissa'])[i])}; γ̄ = {_fmt(gb[i])} (γ = {_fmt(d['gamma'])})"
        )
        lines.extend(_target_lines(d, i, _input_units(config, K_P.shape[0])[1]))
    lines.append(f"  {d['certificate']}")
    for v in d.get("violations", []):
        lines.append(f"  WARNING: {v}")
    return lines


def _cond22(value: Any) -> str:
    """Condition (22) constrains the unactuated block U_uu; a fully actuated system has none (stored as +inf)."""
    return "n/a (no unactuated coordinates)" if float(value) == np.inf else _fmt(value)


def _target_lines(d: Mapping[str, Any], i: int, u_units: tuple[str, ...]) -> list[str]:
    """Per target: is the requested q_d an equilibrium, the holding inputs (in ``u_units``, one per input), the
    quasi-static integral rates."""
    out = []
    kinds = list(d.get("input_kinds") or [])
    names = list(d.get("input_names") or [])
    u = np.atleast_2d(d["u_ff"])[i]
    if "tip_distance" in d:
        tip = float(np.atleast_1d(d["tip_distance"])[i])
        where = f"; its tip is {_fmt(tip)} m from the equilibrium's" if np.isfinite(tip) else ""
        out.append(f"    q_d: equilibrium residual {_fmt(np.atleast_1d(d['equilibrium_residual'])[i])}{where}")
    if names:
        held = ", ".join(f"{n} {_fmt(v)}{' ' + unit if unit else ''}" for n, v, unit in zip(names, u, u_units))
        neg = [n for n, k, v in zip(names, kinds, u) if k == "tendon" and v < 0]
        flag = f"  NEGATIVE tendon tension(s): {', '.join(neg)} (a tendon only pulls)" if neg else ""
        out.append(f"    holding inputs: {held}{flag}")
    rates = np.atleast_2d(d["integral_rates"])[i] if "integral_rates" in d else np.array([np.nan])
    if np.all(np.isfinite(rates)):
        t_s, win = float(np.atleast_1d(d["settle_time"])[i]), float(np.atleast_1d(d["window"])[i])
        short = "  WINDOW TOO SHORT" if t_s > win else ""
        out.append(
            f"    integral rates (quasi-static) {_fmt(rates[0])}…{_fmt(rates[-1])} 1/s, bound k_I/(γ k_P) = "
            f"{_fmt(d['rate_bound'])} 1/s; |θ̃_a| {_fmt(np.atleast_1d(d['initial_error'])[i])} → "
            f"{_fmt(d['settle_tolerance'])} takes ≈ {_fmt(t_s)} s, window {_fmt(win)} s{short}"
        )
    return out


def _simulate_lines(d: Mapping[str, Any], config: Mapping[str, Any]) -> list[str]:
    """Per run: solver statistics, steady-state |θ̃_a| per window and the Cartesian tip error per window
    against both references (the equilibrium with θ_ad, and the requested q_d) with their means beside the
    paper's figure (``system.experiment.paper_tip_error``); then saturation, fallbacks and crossing times."""
    import json

    paper = (((config.get("system") or {}).get("experiment") or {}).get("paper_tip_error") or {})
    first = d["runs"][d["labels"][0]] if d["labels"] else {}
    theta_units = _input_units(config, int(np.shape(first.get("theta_a", np.zeros((0, 0))))[-1]))[0]
    theta_head = f"|θ̃_a| per window ({unit_text(theta_units)})" if any(theta_units) else "|θ̃_a| per window"
    lines = [f"  θ_a from: {d['theta_a_mode']}; {d['t_end']:g} s simulated; steady-state means over the last "
             "10 % of each window; tip error against eq(θ_ad) = the equilibrium with the target's θ_ad, and "
             "against q_d = the configuration the step asked for"]
    head = (f"  {'controller':<12} {'status':<8} {'steps':>6} {'nfev':>6} {'njev':>5}  {theta_head:<32} "
            f"{'tip vs eq(θ_ad) per window':<32} {'mean':<8} {'tip vs q_d per window':<32} {'mean':<8} paper")
    lines.append(head)
    fmt = lambda v: "—" if v is None else _fmt(v)  # noqa: E731
    body, extra = [], []
    for label in d["labels"]:
        r = d["runs"][label]
        met = json.loads(r["metrics_json"])
        wins = [met[k] for k in sorted(met) if k.startswith("window_")]
        # a run without targets (an open loop on its own inputs) has no windows: "—"
        th = ", ".join(fmt(w["theta_error_ss"]) for w in wins) or "—"
        tip = ", ".join(fmt(w["tip_error_ss"]) for w in wins) or "—"
        req = ", ".join(fmt(w.get("tip_error_ss_requested")) for w in wins) or "—"
        sm = met["summary"]
        body.append(
            f"  {label:<12} {r['status']:<8} {r['steps']:>6} {r['nfev']:>6} {r['njev']:>5}  {th:<32} {tip:<32} "
            f"{fmt(sm['tip_error_ss_mean']):<8} {req:<32} {fmt(sm.get('tip_error_ss_requested_mean')):<8} "
            f"{_fmt(paper[label]) if label in paper else '—'}"
        )
        if r["status"] != "success":
            extra.append(f"  {label}: stopped at t = {_fmt(r['t_reached'])} s: {r['message']}")
        elif np.size(r.get("fallback_times", [])):
            extra.append(f"  {label}: {r['message']}")
        extra += _saturation_lines(label, met.get("saturation"))
        for base, cr in (met.get("crossing") or {}).items():
            eq, req = (", ".join(fmt(cr[w][ref]) for w in sorted(cr)) for ref in ("equilibrium", "requested"))
            extra.append(f"  {label} tip error below {base}'s from (s after each step; — = not by the window's "
                         f"end): vs eq(θ_ad) {eq}; vs q_d {req}")
    return lines + body + extra + [f"  note: {note}" for note in d.get("notes") or []]


def _saturation_lines(label: str, sat: Mapping[str, Any] | None) -> list[str]:
    """One line per run: which inputs saturated, for how long and when (first–last saturated sample)."""
    if sat is None:
        return []
    hit = [(k, v) for k, v in sat.items() if v["intervals"]]
    if not hit:
        return [f"  {label}: no input saturated"]
    parts = [f"{k} {_fmt(v['time'])} s ({_fmt(v['first'])}–{_fmt(v['last'])} s)" for k, v in hit]
    return [f"  {label}: saturated inputs (time at the limit, first–last): {', '.join(parts)}"]


def _plot_lines(d: Mapping[str, Any]) -> list[str]:
    lines = [f"  figures/: {', '.join(n for n in d['names'] if n.endswith('.png'))} (and .pdf)"]
    return lines + [f"  note: {note}" for note in d.get("notes", [])]


_LINES = {"model": _model_lines, "check": _check_lines, "synthesize": _synthesize_lines, "gains": _gains_lines,
          "simulate": _simulate_lines, "plot": _plot_lines}


def summary(artifact: Artifact, path: Path) -> str:
    """The readable table a stage prints after writing ``path`` (every string from the artifact escaped
    with :func:`printable`)."""
    head = f"[{printable(artifact.stage)}] {printable(artifact.system)} -> {printable(path)}"
    fn = _LINES.get(artifact.stage)
    if fn is None:
        return head
    data = _printable_tree(artifact.data)
    if artifact.stage in ("gains", "simulate"):
        return "\n".join([head, *fn(data, _printable_tree(yaml.safe_load(artifact.config) or {}))])
    return "\n".join([head, *fn(data)])


def outcome(artifact: Artifact, strict: bool = False) -> str:
    """Verdict of the command whose last artifact is ``artifact``; the CLI maps it to its exit code.

    Returns
    -------
    {"ok", "not_collocated", "not_verified", "not_certified", "failed"}
        "not_collocated": the check did not show the system collocated (a failing or undecided
        column); "not_verified": the synthesis' verification failed; "not_certified": gain conditions
        are violated and ``strict`` (or the config's gains.strict); "failed": a simulation run stopped.
    """
    if artifact.stage == "check" and not artifact.data["collocated"]:
        return "not_collocated"
    if artifact.stage == "synthesize" and not artifact.data["verified"]:
        return "not_verified"
    if artifact.stage == "simulate" and any(r["status"] != "success" for r in artifact.data["runs"].values()):
        return "failed"
    if artifact.stage == "gains" and not artifact.data["certified"]:
        strict = strict or bool(((yaml.safe_load(artifact.config) or {}).get("gains") or {}).get("strict"))
        return "not_certified" if strict else "ok"
    return "ok"


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        f = float(x)
        return f if np.isfinite(f) else str(f)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _is_binary(x: Any) -> bool:
    """A binary payload: the bytes of a file kept in an artifact (the plot stage's PNG/PDF figures are stored as
    1-D uint8 arrays; no other stage stores uint8)."""
    return isinstance(x, np.ndarray) and x.dtype == np.uint8 and x.ndim == 1


def binary_summary(blob: np.ndarray) -> dict[str, Any]:
    """``{"bytes": size, "sha256": hex digest}`` of a binary payload (what ``inspect`` shows instead of it)."""
    raw = np.ascontiguousarray(blob).tobytes()
    return {"bytes": len(raw), "sha256": hashlib.sha256(raw).hexdigest()}


def _summarise_binary(x: Any) -> Any:
    """The payload tree with every binary payload replaced by :func:`binary_summary`."""
    if isinstance(x, Mapping):
        return {k: _summarise_binary(v) for k, v in x.items()}
    return binary_summary(x) if _is_binary(x) else x


def inspect_dict(artifact: Artifact, include_binary: bool = False) -> dict[str, Any]:
    """The stable JSON form of ``collocate inspect --json``.

    Keys: ``format`` (this layout's version), ``stage``, ``system``, ``provenance`` (schema,
    schema_version, package_version, git_revision, inputs), ``data`` (the whole payload: arrays as
    nested lists, non-finite floats as strings "inf"/"nan"; a binary payload — plot.h5's figures — as
    ``{"bytes": n, "sha256": hex}`` unless ``include_binary``, then as its list of byte values) and
    ``verdict`` (check: collocated true/false, synthesize: verified true/false, model: null).
    """
    d = artifact.data
    verdict = {"check": d.get("collocated"), "synthesize": d.get("verified"), "gains": d.get("certified")}.get(
        artifact.stage
    )
    return {
        "format": JSON_FORMAT_VERSION,
        "stage": artifact.stage,
        "system": artifact.system,
        "verdict": verdict,
        "provenance": {
            "schema": "collocate-artifact",
            "schema_version": artifact.schema_version,
            "package_version": artifact.package_version,
            "git_revision": artifact.git_revision,
            "inputs": dict(artifact.inputs),
        },
        "data": _jsonable(d if include_binary else _summarise_binary(d)),
    }


def _gain_text(section: Mapping[str, Any]) -> str:
    """``name: k_p 2500, k_d 10, ...`` of a controller section of the config (every key but ``name``)."""
    keys = ", ".join(f"{printable(k)} {printable(_fmt(v))}" for k, v in section.items() if k != "name" and v is not None)
    return f"{printable(section.get('name', '?'))} ({keys or 'no settings'})"


def _targets_text(steps: Any) -> str:
    """``t = 0 s theta_a [0.5]; t = 10 s q_d [...]`` of a target schedule of the config."""
    parts = []
    for step in steps if isinstance(steps, list) else []:
        if isinstance(step, Mapping):
            what = "; ".join(f"{printable(k)} {printable(v)}" for k, v in step.items() if k != "t")
            parts.append(f"t = {printable(_fmt(step.get('t', 0.0)))} s {what}")
    return "; ".join(parts) or "—"


def _controller_lines(artifact: Artifact) -> list[str]:
    """What produced a gains or simulate artifact: the controller and baselines with their settings as
    configured (``auto`` gains: their values are in gains.h5) and the target schedule."""
    config = yaml.safe_load(artifact.config) or {}
    if not isinstance(config, Mapping):
        return []
    lines = []
    if isinstance(config.get("controller"), Mapping):
        lines.append(f"  controller: {_gain_text(config['controller'])}")
    baselines = config.get("baselines") if artifact.stage == "simulate" else None
    for label, section in (baselines or {}).items() if isinstance(baselines, Mapping) else ():
        if isinstance(section, Mapping):
            lines.append(f"  baseline {printable(label)}: {_gain_text(section)}")
    experiment = ((config.get("system") or {}).get("experiment") or {}) if isinstance(config.get("system"), Mapping) else {}
    steps = config.get("targets") or experiment.get("targets")
    lines.append(f"  targets{'' if config.get('targets') else ' (the system experiment)'}: {_targets_text(steps)}")
    if artifact.stage == "gains":
        for name in ("K_P", "K_D", "K_I"):
            if name in artifact.data:
                lines.append(f"  {name} = {_fmt(np.asarray(artifact.data[name], dtype=float))}")
    return lines


def _binary_lines(data: Mapping[str, Any], include_binary: bool, prefix: str = "") -> list[str]:
    """One line per binary payload: its size and sha256 (and with ``include_binary`` its bytes, base64)."""
    lines = []
    for key in sorted(data):
        value, name = data[key], f"{prefix}{key}"
        if isinstance(value, Mapping):
            lines += _binary_lines(value, include_binary, f"{name}/")
        elif _is_binary(value):
            info = binary_summary(value)
            lines.append(f"  {printable(name)}: {info['bytes']} bytes, sha256 {info['sha256']}")
            if include_binary:
                lines.append("    " + base64.b64encode(np.ascontiguousarray(value).tobytes()).decode("ascii"))
    return lines


def inspect_text(artifact: Artifact, include_binary: bool = False) -> str:
    """The human form of ``collocate inspect``: the stage's summary, what produced a gains/simulate artifact
    (controller, gains, targets), binary payloads as size and sha256 (their bytes in base64 with
    ``include_binary``), provenance."""
    prov = (
        f"  schema v{printable(artifact.schema_version)}, collocate {printable(artifact.package_version)}, "
        f"git {printable(artifact.git_revision[:12] or '—')}"
    )
    inputs = [f"  input {printable(k)}: sha256 {printable(v[:16])}…" for k, v in sorted(artifact.inputs.items())]
    produced = _controller_lines(artifact) if artifact.stage in ("gains", "simulate") else []
    blobs = _binary_lines(artifact.data, include_binary)
    return "\n".join([summary(artifact, artifact.path or Path("?")), *produced, *blobs, prov, *inputs])


def system_table(config_dir: Path | None = None) -> str:
    """``collocate systems``: name, n, m and description of every system config found.

    Each file is checked by :func:`collocate.core.config_files.check_yaml_text` before anything else reads
    it (no alias expansion, no interpolation, no tags): a bad file is listed with its one-line reason,
    the others are still listed. n, m and the description come from each factory's outline of the file
    (:func:`collocate.models.registry.system_outline`): no model is built, no expression parsed. Every
    string from a file is escaped with :func:`printable`.
    """
    sources: dict[str, Any] = {}
    for p in sorted(files("collocate.conf").joinpath("system").iterdir(), key=lambda p: p.name):
        if p.name.endswith(".yaml"):
            sources[p.name[:-5]] = p
    if config_dir is not None:
        for p in sorted((config_dir / "system").glob("*.yaml")):
            sources[p.stem] = p
    rows = [f"{'system':<20} {'n':>3} {'m':>3}  description"]
    for name, src in sources.items():
        try:
            text = read_yaml_text(src) if isinstance(src, Path) else src.read_text()
            cfg = check_yaml_text(text, src, data=True)
            cfg = {**cfg, "source": str(src)}
            n, m, description = system_outline(cfg)  # read from the file: nothing is built (issue 12)
            rows.append(f"{printable(name):<20} {n:>3} {m:>3}  {printable(description)}")
        except Exception as exc:  # noqa: BLE001 - a broken file is listed, not fatal
            rows.append(f"{printable(name):<20} {'?':>3} {'?':>3}  (cannot be built: {printable(exc)})")
    return "\n".join(rows)
