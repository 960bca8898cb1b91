# collocate's root config. Groups: system/ (which model), actuation/ (thread routing of soft models),
# controller/ (later stages). Keep ${hydra:...} interpolations out of this tree: dvc composes it.
defaults:
  - system: soft_arm            # the Sec. VII experiment is the default `collocate run`
  - optional actuation: null
  - controller: p_sati_d
  - controller@baselines.pd_plus_q: pd_plus_q   # compared with the selected controller (Sec. VII)
  - override hydra/job_logging: none
  - _self_

# Where stage artifacts go; null means outputs/<system.name>/<key>, the key a readable string of the command
# line's setting overrides ("default" for none; collocate.stages.folders), so runs with other settings never
# overwrite each other (multirun: the job's own folder under the sweep's).
output_dir: null
# The content-addressed artifact cache shared by sweep jobs and later runs (`collocate cache info|clear`):
# a stage computed with the same settings, inputs and code is copied from it instead of recomputed.
cache: true
cache_dir: null           # null = outputs/.cache

check:
  method: auto            # auto | symbolic | numeric
  samples: 64             # configurations sampled in the domain (rank, σ_min, numeric symmetry)
  seed: 0
  symbolic_timeout: 5.0   # seconds sympy may spend on one column; 0 = finite differences only; running out = error (exit 1)
  fd_step: null           # finite-difference step; null = chosen from the domain scale

synthesize:
  method: auto            # auto | symbolic | numeric
  theta_u: null           # list of expressions for the unactuated coordinates; null = eq. (11)
  quadrature_nodes: 24    # Gauss–Legendre nodes of the homotopy integral (numeric path)
  samples: 16             # configurations where the synthesis is verified
  seed: 1
  symbolic_timeout: 10.0  # seconds per sympy step (integration, proofs, det J_h); running out = error (exit 1)

# Target schedule of the gains/simulate stages: steps [{t: s, theta_a: [...] | q_d: [...] | u: [...]}].
# null = the selected system's experiment.targets.
targets: null

gains:
  samples: 256            # domain samples for (21), (22) and α = sup λ_max(U_au U_uu⁻¹ U_ua − U_aa)
  seed: 0
  refine: null            # evaluations of the local refinement of α (null = min(40 n, 200), 0 = off)
  domain: null            # a smaller box [[lo, hi], ...] to sample (when the model's domain has singularities)
  strict: false           # true: violated conditions fail the stage (exit 4), as `collocate gains --strict`
  settle_tolerance: 1.0e-4  # |θ̃_a| (units of θ_a) whose quasi-static settling time (24) is reported per target

simulation:
  t_end: null             # s; null = the system's experiment.t_end
  q0: null                # initial configuration; null = q* (the straight rod for soft models), at rest
  qdot0: null
  theta_a: auto           # θ_a read by the controllers: auto (closed form / quadrature / the model's y, as
                          # synthesized), closed_form, quadrature, model, or online (∫ Aᵀq̇ dt, as the paper)
  compare: true           # also simulate every controller of `baselines` on the same targets
  workers: auto           # processes for the runs (controller + baselines, independent): auto = min(runs, usable
                          # cores), 1 inside a multirun job unless set; any count gives the same simulate.h5
  solver:
    method: CVODE         # CVODE (SUNDIALS, optional scikit-sundae: ≈ 2× faster on Sec. VII; BDF without it), BDF or Radau (implicit: soft rods are stiff)
    rtol: 1.0e-6
    atol: 1.0e-8
    max_step: null        # s; null = no limit
    output_dt: 0.01       # s, uniform output grid
    jacobian: analytic    # analytic (the model's ∂bias/∂q̇, one LU of M, differences only in q: n + 1 dynamics calls),
                          # fd (forward differences, N + 1 evaluations) or scipy (its adaptive num_jac)

plot:
  window_length: 1.0      # s shown after each target step in Fig. 7 (the paper's 1-s sub-intervals)
  units: {}               # axis units {theta, q, u}; default the system's experiment.units, else m / N
  workers: auto           # processes rendering the figures and frames (auto: one per idle core); same bytes, not part of the key
  animation:              # figures/animation.mp4|gif of the runs side by side (`make run` turns it on)
    enabled: false        # off by default: rendering takes seconds to minutes
    fps: 15               # frames per second of the MP4
    duration: null        # s of video; null = real time (the simulated horizon)
    gif_fps: 5            # frames per second of the GIF (a subsample of the MP4's frames)
    width: 960            # px of the MP4 (multiple of 16)
    height: 480
    gif_scale: 0.5        # GIF size relative to the MP4
    formats: [mp4, gif]

# Hydra's own settings: no timestamped run folders (artifacts live at deterministic paths under
# outputs/), no .hydra/ copies or log files in tracked folders; each sweep gets its own folder, named by its
# overrides (COLLOCATE_SWEEP_KEY, set by `collocate ... -m`), and each of its jobs a subfolder named by the
# job's overrides (deterministic too): a second sweep never overwrites the first one's multirun.yaml.
hydra:
  run:
    dir: .
  output_subdir: null
  sweep:
    dir: outputs/multirun/${oc.env:COLLOCATE_SWEEP_KEY,default}
    subdir: ${hydra:job.override_dirname}
  job:
    chdir: false
