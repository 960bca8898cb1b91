# collocate as a dvc pipeline, parametrised over systems and experiments: every stage runs once per entry of
# `runs` (dvc's `foreach`; a stage is named `<stage>@<entry>`, e.g. `gains@double_well`), each entry in its own
# folder outputs/dvc/<entry>/, so entries (and `collocate run` outside dvc, which writes outputs/<system>/<key>/)
# never overwrite each other's results.
#
# An entry's config is a file composed beforehand from conf/ (`params`): the default experiment's is
# params.yaml, which dvc recomposes on `dvc exp run -S key=value` (see .dvc/config [hydra]), so every `-S`
# override reaches the program; the others are dvc/params/<entry>.yaml, conf/ composed with the entry's
# `overrides` (tests/stages/test_dvc.py keeps every file in step with conf/; change one with
# `dvc exp run -S 'dvc/params/double_well.yaml:controller.k_p=5'`). Each command recomputes its own artifact
# and reuses the (current) upstream ones.
#
# The commands call the venv's collocate (`collocate`, default .venv/bin/collocate, what `make install`
# creates), so no activated environment is needed; with collocate installed elsewhere, change that var.
# Every stage depends on the whole package (pipeline/collocate, cli, conf) rather than on a hand-kept list of
# modules; the runner itself also recomputes an artifact whose code_version differs from the running code's.
# `dvc metrics show` reads metrics_summary.json (a few flat numbers per controller), `dvc plots show` the
# CSV tables the plot stage writes (tip error, θ_a error, peak input against time, one line per controller).
vars:
  - collocate: .venv/bin/collocate
  - runs:
      soft_arm:           # Sec. VII: the default `collocate run`
        params: params.yaml
        overrides: ""
        controllers: [p_sati_d, pd_plus_q]
      double_well:        # two carts on a bistable spring: gains derived for the system (auto)
        params: dvc/params/double_well.yaml
        overrides: system=double_well
        controllers: [p_sati_d, pd_plus_q]
      spring_mechanism:   # Ex. 3, fully actuated PD+ (23) with K_P from the certificate
        params: dvc/params/spring_mechanism.yaml
        overrides: +experiment=spring_mechanism
        controllers: [pd_plus, pd_plus_q]

stages:
  model:
    foreach: ${runs}
    do:
      cmd: ${collocate} model --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - system
      deps: [pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/model.h5"]
  check:
    foreach: ${runs}
    do:
      cmd: ${collocate} check --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - check
      deps: ["outputs/dvc/${key}/model.h5", pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/check.h5"]
  synthesize:
    foreach: ${runs}
    do:
      cmd: ${collocate} synthesize --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - synthesize
      deps: ["outputs/dvc/${key}/model.h5", "outputs/dvc/${key}/check.h5", pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/synthesize.h5"]
  gains:
    foreach: ${runs}
    do:
      cmd: ${collocate} gains --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - targets
            - controller
            - gains
      deps: ["outputs/dvc/${key}/synthesize.h5", pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/gains.h5"]
  simulate:
    foreach: ${runs}
    do:
      cmd: ${collocate} simulate --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - simulation
            - baselines
      deps: ["outputs/dvc/${key}/gains.h5", pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/simulate.h5", "outputs/dvc/${key}/metrics.json"]
      metrics:
        - outputs/dvc/${key}/metrics_summary.json:
            cache: false
  plot:
    foreach: ${runs}
    do:
      cmd: ${collocate} plot --params ${item.params} output_dir=outputs/dvc/${key}
      params:
        - ${item.params}:
            - plot
      deps: ["outputs/dvc/${key}/simulate.h5", pipeline/collocate, cli, conf]
      outs: ["outputs/dvc/${key}/plot.h5", "outputs/dvc/${key}/figures", "outputs/dvc/${key}/plots"]

plots:
  - tip error (m):
      template: linear
      x: t
      y:
        outputs/dvc/soft_arm/plots/tip_error.csv: [p_sati_d, pd_plus_q]
  - theta_a error:
      template: linear
      x: t
      y:
        outputs/dvc/soft_arm/plots/theta_a.csv: [p_sati_d, pd_plus_q]
        outputs/dvc/double_well/plots/theta_a.csv: [p_sati_d, pd_plus_q]
        outputs/dvc/spring_mechanism/plots/theta_a.csv: [pd_plus, pd_plus_q]
  - peak input:
      template: linear
      x: t
      y:
        outputs/dvc/soft_arm/plots/inputs.csv: [p_sati_d, pd_plus_q]
        outputs/dvc/double_well/plots/inputs.csv: [p_sati_d, pd_plus_q]
        outputs/dvc/spring_mechanism/plots/inputs.csv: [pd_plus, pd_plus_q]
