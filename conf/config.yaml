# collocate's root config. Groups: system/ (which model), actuation/ (thread routing of soft models),
# controller/ (later stages). Keep ${hydra:...} interpolations out of this tree: dvc composes it.
defaults:
  - system: spring_mechanism
  - optional actuation: null
  - override hydra/job_logging: none
  - _self_

# Where stage artifacts go; null means outputs/<system.name> (multirun: the job's own folder).
output_dir: null

check:
  method: auto            # auto | symbolic | numeric
  samples: 64             # configurations sampled in the domain (rank, σ_min, numeric symmetry)
  seed: 0
  symbolic_timeout: 5.0   # seconds sympy may spend deciding one column before the numeric fallback
  fd_step: null           # finite-difference step; null = chosen from the domain scale

synthesize:
  method: auto            # auto | symbolic | numeric
  theta_u: null           # list of expressions for the unactuated coordinates; null = eq. (11)
  quadrature_nodes: 24    # Gauss–Legendre nodes of the homotopy integral (numeric path)
  samples: 16             # configurations where the synthesis is verified
  seed: 1
  symbolic_timeout: 10.0

# Hydra's own settings: no timestamped run folders (artifacts live at deterministic paths under
# outputs/), no .hydra/ copies or log files in tracked folders; sweep jobs each get their own folder
# named by their overrides (deterministic too).
hydra:
  run:
    dir: .
  output_subdir: null
  sweep:
    dir: outputs/multirun
    subdir: ${hydra:job.override_dirname}
  job:
    chdir: false
