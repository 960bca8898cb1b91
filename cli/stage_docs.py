"""What each stage command's ``--help`` says (data only: ``collocate --help`` lists the stages with their
short lines without importing anything heavy; :mod:`collocate.cli.help` renders the full help)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StageDoc:
    """What ``collocate STAGE --help`` says about one stage.

    Attributes
    ----------
    short : str
        The one line of ``collocate --help``'s command list (no period inside: click would cut it there).
    does : str
        What the stage computes, with the paper's equation numbers.
    reads, writes : str
        The artifacts it reads from and writes to the output folder.
    exit_codes : str
        The stage's exit codes besides 0 (success), 1 (other failure) and 2 (usage or configuration error).
    example : str
        One command line.
    """

    short: str
    does: str
    reads: str
    writes: str
    exit_codes: str
    example: str


_OUT = "the output folder (outputs/<system>/<key>/ by default, the key naming the non-default settings; `output_dir=DIR` sets it)"

STAGE_DOCS: dict[str, StageDoc] = {
    "model": StageDoc(
        "Build the model: M, bias forces, potential, damping and A(q)",
        "Builds the model of the selected system (M(q), c(q, q̇), ∂U/∂q, ∂F/∂q̇, A(q)) from its YAML file "
        "(conf/system/<name>.yaml or --config-dir DIR/system/<name>.yaml) and an `actuation=` routing.",
        "the system config only", f"model.h5 in {_OUT}", "—", "collocate model system=satellite"),
    "check": StageDoc(
        "Collocation test (eq. 4) and rank of A(q); exit 3 if not collocated",
        "Tests whether every needed column of A(q) is a gradient (eq. (4)), symbolically with sympy or by "
        "finite differences; surveys the rank of A over the domain; selects A_a (eq. (9)) or the columns of "
        "an overactuated system (Cor. 1).",
        "model.h5 (rebuilt when missing or stale)", f"check.h5 in {_OUT}",
        "3 not collocated, or a column undecided", "collocate check system=satellite"),
    "synthesize": StageDoc(
        "Actuation coordinates y = g(q) and theta = h(q) (Thm 1, Cor 1, Thm 2); exit 5 if not verified",
        "Builds y = g(q) with J_g = Aᵀ and θ = h(q) = (y, θ_u) that puts the input in the form (I; 0) u, in "
        "closed form or by Gauss–Legendre quadrature of the homotopy integral, and verifies both on samples.",
        "model.h5, check.h5", f"synthesize.h5 in {_OUT}",
        "3 not collocated (names the failing columns), 5 verification failed (the artifact is still written)",
        "collocate synthesize system=pcc system.bodies=4"),
    "gains": StageDoc(
        "Targets, gains and the certificate of Cor. 2; --strict: exit 4 if violated",
        "Turns the targets into θ_ad, selects the controller's gains and certifies them (Cor. 2: K_P > αI, "
        "conditions (21)-(22), γ > γ̄ for P-satI-D (24)); per target the equilibrium residual of q_d, the "
        "holding inputs and the quasi-static integral rates.",
        "model.h5, check.h5, synthesize.h5", f"gains.h5 in {_OUT}",
        "4 a condition of Cor. 2 violated and --strict (or gains.strict=true), 5 coordinates not verified",
        "collocate gains system=double_well controller=pd_plus controller.k_d=1 --strict"),
    "simulate": StageDoc(
        "Simulate the closed loop(s): PD+ (23), P-satI-D (24), PD+ in q (25)",
        "Simulates the selected controller and every baseline on the targets with an implicit stiff solver; "
        "prints |θ̃_a| and the tip error per window against eq(θ_ad) and q_d, saturation and crossing times.",
        "model.h5 … gains.h5", f"simulate.h5 and metrics.json in {_OUT}",
        "1 a run stopped (solver failure, NaN, invalid state; the partial trajectory is written), 5 coordinates "
        "not verified", "collocate simulate system=double_well controller=pd_plus controller.k_d=1"),
    "plot": StageDoc(
        "Figures 6-8, energy and Lyapunov plots, tip error (PNG and PDF)",
        "Draws the paper's Figs. 6–8 (inputs, coordinates per window, shapes), energy / Lyapunov functions and "
        "the tip error against both references.",
        "model.h5 … simulate.h5", f"plot.h5 and figures/*.png|pdf in {_OUT}", "—", "collocate plot"),
    "run": StageDoc(
        "Every stage that applies, in order (recomputes all)",
        "Runs model, check, synthesize, gains, simulate and plot in order, recomputing each; stops before the "
        "stages that do not apply (e.g. no gains for a system given by A(q) only).",
        "the system config", f"every stage's artifact in {_OUT}",
        "those of the stage that ends the run (3, 4 with --strict, 5; 1 when a simulation stopped)",
        "collocate run system=spring_mechanism"),
}

#: Flags every stage command understands besides hydra's own (``--strict`` only where the gains stage runs).
STRICT_STAGES: frozenset[str] = frozenset({"gains", "simulate", "plot", "run"})
