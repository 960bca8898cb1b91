"""What the command line prints: stage summaries, ``inspect`` (text and JSON) and ``systems``.

Everything here reads artifacts (or configs) and formats them; nothing computes model quantities.
The JSON form of ``inspect`` is stable (documented in the README): keys are only ever added.
"""

from __future__ import annotations

import unicodedata
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from collocate.schema import Artifact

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
    verdict = "COLLOCATED" if d["collocated"] else "NOT COLLOCATED"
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
            f"  {int(key) + 1:>6}  {'ok' if c['integrable'] else 'FAILS':<10} {c['decided_by']:<10} "
            f"{_fmt(ratio) if ratio is not None else '—':>12}  {failing or '—'}"
        )
    r = d["rank"]
    drops = np.asarray(r["deficient"])
    lines.append(
        f"  rank at q*: {r['reference_rank']} (σ_min {_fmt(r['reference_sigma_min'])}); over "
        f"{len(r['sigma_min'])} samples min σ_min = {_fmt(r['min_sigma_min'])} at q = {_fmt(r['argmin_sigma_min'])}"
    )
    if "origin" in r:
        o = r["origin"]
        full = "full rank" if o["rank"] == min(d["n"], d["m"]) else "RANK DROP"
        lines.append(f"  rank at q = 0 (e.g. a straight soft rod): {o['rank']} ({full}, "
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
    for note in d.get("notes", []):
        lines.append(f"  note: {note}")
    return lines


def _model_lines(d: Mapping[str, Any]) -> list[str]:
    kind = "closed form" if d["has_closed_form"] else "numeric"
    dyn = "with dynamics" if d["has_dynamics"] else "A(q) only"
    return [f"  n = {d['n']}, m = {d['m']} ({kind}, {dyn}); q = ({', '.join(d['coordinates'])})"]


def _gains_lines(d: Mapping[str, Any]) -> list[str]:
    K_P = np.atleast_2d(d["K_P"])
    lines = [
        f"  α = {_fmt(d['alpha'])} (sup of λ_max(U_au U_uu⁻¹ U_ua − U_aa), {d['alpha_source']}); "
        f"λ_min(K_P) = {_fmt(float(np.linalg.eigvalsh(0.5 * (K_P + K_P.T))[0]))}"
        f"{' (auto)' if d['kp_auto'] else ''}, margin {_fmt(d['kp_margin'])}",
        f"  (22) min eig U_uu = {_fmt(d['cond22_min_eig'])}; (21) min eig D = {_fmt(d['cond21_min_eig'])}",
    ]
    gb = np.atleast_1d(d["gamma_bar"])
    for i, t in enumerate(np.atleast_1d(d["t_start"])):
        lines.append(
            f"  target {i + 1} (t = {_fmt(t)} s, {d['kind'][i]}): spectral abscissa P-satI-D "
            f"{_fmt(np.atleast_1d(d['sati_abscissa'])[i])}, PD+ {_fmt(np.atleast_1d(d['pd_plus_abscissa'])[i])}, "
            f"PD+ in q {_fmt(np.atleast_1d(d['pd_plus_q_abscissa'])[i])}; γ̄ = {_fmt(gb[i])} (γ = {_fmt(d['gamma'])})"
        )
    lines.append(f"  {d['certificate']}")
    for v in d.get("violations", []):
        lines.append(f"  WARNING: {v}")
    return lines


def _simulate_lines(d: Mapping[str, Any], config: Mapping[str, Any]) -> list[str]:
    import json

    paper = (((config.get("system") or {}).get("experiment") or {}).get("paper_tip_error") or {})
    lines = [f"  θ_a from: {d['theta_a_mode']}; {d['t_end']:g} s simulated"]
    head = f"  {'controller':<12} {'status':<8} {'steps':>6} {'nfev':>6} {'njev':>5}  steady-state |θ̃_a| per window"
    lines.append(head + "   tip error (m) per window   mean tip error (paper)")
    for label in d["labels"]:
        r = d["runs"][label]
        met = json.loads(r["metrics_json"])
        wins = [met[k] for k in sorted(met) if k.startswith("window_")]
        th = ", ".join(_fmt(w["theta_error_ss"]) for w in wins)
        tip = ", ".join(_fmt(w["tip_error_ss"]) if w["tip_error_ss"] is not None else "—" for w in wins)
        mean = met["summary"]["tip_error_ss_mean"]
        ref = f" ({_fmt(paper[label])})" if label in paper else ""
        lines.append(
            f"  {label:<12} {r['status']:<8} {r['steps']:>6} {r['nfev']:>6} {r['njev']:>5}  {th:<32} {tip:<26} "
            f"{_fmt(mean) if mean is not None else '—'}{ref}"
        )
        if r["status"] != "success":
            lines.append(f"  {label}: stopped at t = {_fmt(r['t_reached'])} s: {r['message']}")
    return lines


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
    if artifact.stage == "simulate":
        return "\n".join([head, *fn(data, _printable_tree(yaml.safe_load(artifact.config) or {}))])
    return "\n".join([head, *fn(data)])


def exit_code(artifact: Artifact, strict: bool = False) -> int:
    """Exit status of the command whose last artifact is ``artifact``: 3 when the system is not
    collocated; 4 when gain conditions are violated and ``strict`` (or the config's gains.strict)."""
    if artifact.stage == "check" and not artifact.data["collocated"]:
        return 3
    if artifact.stage == "simulate" and any(r["status"] != "success" for r in artifact.data["runs"].values()):
        return 1
    if artifact.stage == "gains" and not artifact.data["certified"]:
        strict = strict or bool(((yaml.safe_load(artifact.config) or {}).get("gains") or {}).get("strict"))
        return 4 if strict else 0
    return 0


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


def inspect_dict(artifact: Artifact) -> dict[str, Any]:
    """The stable JSON form of ``collocate inspect --json``.

    Keys: ``format`` (this layout's version), ``stage``, ``system``, ``provenance`` (schema,
    schema_version, package_version, git_revision, inputs), ``data`` (the whole payload: arrays as
    nested lists, non-finite floats as strings "inf"/"nan") and ``verdict`` (check: collocated true/false,
    synthesize: verified true/false, model: null).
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
        "data": _jsonable(d),
    }


def inspect_text(artifact: Artifact) -> str:
    """The human form of ``collocate inspect``."""
    prov = (
        f"  schema v{printable(artifact.schema_version)}, collocate {printable(artifact.package_version)}, "
        f"git {printable(artifact.git_revision[:12] or '—')}"
    )
    inputs = [f"  input {printable(k)}: sha256 {printable(v[:16])}…" for k, v in sorted(artifact.inputs.items())]
    return "\n".join([summary(artifact, artifact.path or Path("?")), prov, *inputs])


def system_table(config_dir: Path | None = None) -> str:
    """``collocate systems``: name, n, m and description of every system config found.

    Each file is checked by :func:`collocate.config_files.check_yaml_text` before anything else reads
    it (no alias expansion, no interpolation, no tags): a bad file is listed with its one-line reason,
    the others are still built. Every string from a file is escaped with :func:`printable`.
    """
    from importlib.resources import files

    from collocate.config_files import check_yaml_text, read_yaml_text
    from collocate.systems import build_system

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
            system = build_system(cfg)
            rows.append(f"{printable(name):<20} {system.n:>3} {system.m:>3}  {printable(system.description)}")
        except Exception as exc:  # noqa: BLE001 - a broken file is listed, not fatal
            rows.append(f"{printable(name):<20} {'?':>3} {'?':>3}  (cannot be built: {printable(exc)})")
    return "\n".join(rows)
