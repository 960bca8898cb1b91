"""A report per run: ``report.md`` and a self-contained ``report.html`` beside the artifacts.

Built from the artifacts of one output folder alone (``collocate report PATH`` rebuilds it; the plot stage
writes it after the figures): the system and the provenance of every artifact, the check's verdict and rank
survey, the coordinates found, the certificate of Cor. 2 (α, conditions (21) and (22), γ̄, the rate bound
of the integral of (24)), the metrics of every controller against both references (the equilibrium of
θ_ad and the requested q_d), every figure and the animation. The HTML embeds the PNG figures and the GIF
as base64 ``data:`` URIs (no network, no other file needed) and links the MP4 and the PDFs relatively;
the Markdown links them all relatively (``figures/...``). Nothing in either depends on a clock.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from collocate.artifacts.schema import STAGES, Artifact, ArtifactError, read_artifact, write_bytes_atomic
from collocate.report.style import law_title

#: Media files the plot stage writes beside the figures, if any (see :mod:`collocate.report.animation`).
ANIMATIONS: tuple[str, ...] = ("figures/animation.gif", "figures/animation.mp4")


@dataclass(frozen=True)
class Section:
    """One section of the report: a title, paragraphs, tables (header, rows) and images (file, caption)."""

    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[tuple[tuple[str, ...], tuple[tuple[str, ...], ...]], ...] = ()
    images: tuple[tuple[str, str], ...] = field(default=())


def _num(x: Any, digits: int = 3) -> str:
    """A number for a table: 3 significant digits, — for None/NaN."""
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "—" if not np.isfinite(v) else f"{v:.{digits}g}"


def _nums(values: Any) -> str:
    return ", ".join(_num(v) for v in np.ravel(np.asarray(values, dtype=float)))


def load_artifacts(folder: Path, read: Mapping[str, Artifact] | None = None) -> dict[str, Artifact]:
    """Every stage artifact present in ``folder`` (each read and checked: digest, schema); those in ``read``
    (already read from this folder's files, e.g. by the runner) are not read again."""
    known = read or {}
    return {stage: known[stage] if stage in known else read_artifact(folder / f"{stage}.h5", stage=stage)
            for stage in STAGES if (folder / f"{stage}.h5").is_file()}


def _provenance(arts: Mapping[str, Artifact]) -> Section:
    first = next(iter(arts.values()))
    rows = tuple((stage, a.digest[:16], a.code_version[-16:], a.git_revision[:12] or "—") for stage, a in arts.items())
    return Section(
        f"System {first.system}",
        (f"collocate {first.package_version}; artifacts of this folder, each checked (digest, schema) when read.",),
        ((("artifact", "digest", "code version", "git revision"), rows),),
    )


def _check(a: Artifact) -> Section:
    d = a.data
    verdict = "collocated" if d.get("collocated") else "NOT collocated (or undecided)"
    decided = sorted({str(c.get("decided_by")) for c in (d.get("columns") or {}).values()})
    rank = d.get("rank") or {}
    ranks = np.asarray(rank.get("ranks", []))
    rows = (("rank at q*", _num(rank.get("reference_rank"))), ("samples", str(ranks.size)),
            ("rank drops", str(np.asarray(rank.get("deficient", [])).size)),
            ("min σ_min over samples", _num(rank.get("min_sigma_min"))),
            ("σ_min / σ_max at q*", _num(rank.get("reference_scaled_ratio"))))
    text = (f"**{verdict}** (eq. (4)); actuation: {d.get('actuation')}; n = {d.get('n')}, m = {d.get('m')}; "
            f"columns decided by {', '.join(decided) or '—'}.",
            *(str(r) for r in d.get("reasons") or ()))
    return Section("Collocation check", text, ((("rank survey of A(q)", "value"), rows),))


def _coordinates(a: Artifact) -> Section:
    d = a.data
    ver = d.get("verification") or {}
    y = d.get("y_expressions") or []
    tu = d.get("theta_u_expressions") or []
    text = [f"method: {d.get('method')}; verified: {'yes' if d.get('verified') else 'NO'}."]
    if y:
        text.append("y = g(q): " + "; ".join(f"`{e}`" for e in y))
    else:
        text.append("y = g(q): the model's own actuation coordinates (actuator lengths).")
    if tu:
        text.append("θ_u: " + "; ".join(f"`{e}`" for e in tu))
    if d.get("det_J_h") is not None:
        text.append(f"det J_h = `{d.get('det_J_h')}`")
    rows = tuple((k, _num(ver[k])) for k in ("jacobian_residual", "analytic_jacobian_residual", "power_invariance_residual",
                                           "min_abs_det", "max_condition") if k in ver)
    return Section("Coordinates (Thms. 1–2)", tuple(text), ((("verification", "value"), rows),) if rows else ())


def _certificate(a: Artifact) -> Section:
    d = a.data
    rows = [("α (sup of the Schur complement)", _num(d.get("alpha"))), ("k_P", _num(d.get("k_P"))),
            ("k_D", _num(d.get("k_D"))), ("(21): min eigenvalue", _num(d.get("cond21_min_eig"))),
            ("(22): min eigenvalue", _num(d.get("cond22_min_eig"))), ("γ", _num(d.get("gamma"))),
            ("γ̄ per target (linearized stability)", _nums(d.get("gamma_bar", []))),
            ("certified", "yes" if d.get("certified") else "NO")]
    if d.get("rate_bound") is not None:
        rates = np.asarray(d.get("integral_rates", []), dtype=float)
        rows += [("rate bound k_I/(γ k_P) (s⁻¹)", _num(d.get("rate_bound"))),
                 ("slowest integral rate per target (s⁻¹)", _nums(rates.min(axis=1)) if rates.size else "—"),
                 ("settling time to tolerance per target (s)", _nums(d.get("settle_time", [])))]
    notes = tuple(str(n) for n in d.get("notes") or ())
    return Section("Gain certificate (Cor. 2)", (str(d.get("certificate", "")),) + notes,
                   ((("quantity", "value"), tuple(rows)),))


def _metrics(a: Artifact) -> Section:
    header = ("controller", "window", "|θ̃_a| ss", "tip vs eq(θ_ad) (m)", "tip vs q_d (m)", "settling (s)", "peak u")
    rows = []
    for label in a.data["labels"]:
        m = json.loads(a.data["runs"][label]["metrics_json"])
        windows = sorted((k for k in m if k.startswith("window_")), key=lambda k: int(k.split("_")[1]))
        for w in windows:
            v = m[w]
            rows.append((law_title(label), str(int(w.split("_")[1]) + 1), _num(v.get("theta_error_ss")),
                         _num(v.get("tip_error_ss")), _num(v.get("tip_error_ss_requested")),
                         _num(v.get("settling_time")), _num(v.get("u_peak"))))
        s = m.get("summary") or {}
        rows.append((law_title(label), "mean", _num(s.get("theta_error_ss_mean")), _num(s.get("tip_error_ss_mean")),
                     _num(s.get("tip_error_ss_requested_mean")), "", _num(s.get("u_peak"))))
    status = "; ".join(f"{law_title(lb)}: {a.data['runs'][lb].get('status', '?')}" for lb in a.data["labels"])
    return Section("Closed loops: metrics (steady state = last 10 % of a window)", (f"status: {status}.",),
                   ((header, tuple(rows)),))


def _figures(a: Artifact, folder: Path) -> Section:
    names = [str(n) for n in a.data.get("names", []) if str(n).endswith(".png")]
    images = tuple((f"figures/{n}", n[:-4].replace("_", " ")) for n in names)
    media = tuple(p for p in ANIMATIONS if (folder / p).is_file())
    text = tuple(f"[{Path(p).name}]({p}) sha256 {hashlib.sha256((folder / p).read_bytes()).hexdigest()[:16]}"
                 for p in media) or ("no animation (enable with `plot.animation.enabled=true`)",)
    gif = tuple((p, "animation") for p in media if p.endswith(".gif"))
    return Section("Figures and animation", text, (), gif + images)


def build_sections(arts: Mapping[str, Artifact], folder: Path) -> list[Section]:
    """The report's sections for the artifacts present (a missing stage leaves its section out)."""
    out = [_provenance(arts)]
    for stage, fn in (("check", _check), ("synthesize", _coordinates), ("gains", _certificate),
                      ("simulate", _metrics)):
        if stage in arts:
            out.append(fn(arts[stage]))
    if "plot" in arts:
        out.append(_figures(arts["plot"], folder))
    return out


def to_markdown(sections: Sequence[Section]) -> str:
    """The report as Markdown (tables as pipes, images as relative links)."""
    lines = []
    for k, s in enumerate(sections):
        lines += [f"{'#' if k == 0 else '##'} {s.title}", ""]
        lines += [p + "\n" for p in s.paragraphs]
        for header, rows in s.tables:
            lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
            lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
            lines.append("")
        lines += [f"![{cap}]({path})\n" for path, cap in s.images]
    return "\n".join(lines).rstrip() + "\n"


def _data_uri(path: Path) -> str:
    kind = {".png": "image/png", ".gif": "image/gif"}[path.suffix]
    return f"data:{kind};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def to_html(sections: Sequence[Section], folder: Path) -> str:
    """The report as one HTML page: images embedded (base64), links relative, no script, no network."""
    e = html.escape
    body = []
    for k, s in enumerate(sections):
        body.append(f"<h{1 if k == 0 else 2}>{e(s.title)}</h{1 if k == 0 else 2}>")
        body += [f"<p>{_inline(p)}</p>" for p in s.paragraphs]
        for header, rows in s.tables:
            body.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>")
            body += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in rows]
            body.append("</table>")
        for path, cap in s.images:
            body.append(f'<figure><img src="{_data_uri(folder / path)}" alt="{e(cap)}" data-file="{e(path)}">'
                        f'<figcaption><a href="{e(path)}">{e(cap)}</a></figcaption></figure>')
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}table{border-collapse:collapse;"
             "margin:.5em 0}td,th{border:1px solid #999;padding:2px 6px;text-align:left}img{max-width:100%}"
             "code{background:#eee}")
    title = e(sections[0].title if sections else "collocate report")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{title}</title><style>{style}</style>"
            f"</head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def _inline(text: str) -> str:
    """Escape ``text`` and turn its Markdown bits (`code`, **bold**, [name](link)) into HTML."""
    out = html.escape(text)
    out = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r'<a href="\2">\1</a>', out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def write_report(folder: str | Path, read: Mapping[str, Artifact] | None = None) -> list[Path]:
    """Write ``report.md`` and ``report.html`` in ``folder`` from its artifacts; returns both paths.

    ``read``: artifacts of this folder already read (the plot stage's inputs and its own), by stage name;
    the others are read here (reading and checking them is most of the report's time).

    Raises
    ------
    ArtifactError
        An artifact of the folder is refused (edited, corrupt, another schema) or there is none.
    StorageError
        A write failed.
    """
    folder = Path(folder)
    arts = load_artifacts(folder, read)
    if not arts:
        raise ArtifactError(f"{folder}: no artifact (model.h5 … plot.h5) to report on")
    sections = build_sections(arts, folder)
    md, page = folder / "report.md", folder / "report.html"
    write_bytes_atomic(to_markdown(sections).encode("utf-8"), md)
    write_bytes_atomic(to_html(sections, folder).encode("utf-8"), page)
    return [md, page]
