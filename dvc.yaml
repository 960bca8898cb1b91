# The default experiment (Sec. VII: soft arm, P-satI-D in y against the q-space PD+) as a dvc pipeline.
# params.yaml is conf/ composed by hydra (dvc does it on `dvc exp run`, see .dvc/config [hydra]);
# every stage command reads it (`--params`), so `dvc exp run -S controller.k_i=1000` reaches the program.
# `dvc repro` runs what is out of date; a second `dvc repro` does nothing; `dvc metrics show` prints
# metrics.json. Each command recomputes its own artifact and reuses the (current) upstream ones.
vars:
  - out: outputs/soft_arm

stages:
  model:
    cmd: collocate model --params params.yaml
    params: [system]
    deps: [pipeline/collocate/stages/model.py, pipeline/collocate/models, pipeline/collocate/soft, pipeline/collocate/core/system.py, pipeline/collocate/core/expressions.py,
           pipeline/collocate/models/lagrangian.py]
    outs: ["${out}/model.h5"]
  check:
    cmd: collocate check --params params.yaml
    params: [check]
    deps: ["${out}/model.h5", pipeline/collocate/stages/check.py, pipeline/collocate/theory/integrability.py, pipeline/collocate/core/numeric.py]
    outs: ["${out}/check.h5"]
  synthesize:
    cmd: collocate synthesize --params params.yaml
    params: [synthesize]
    deps: ["${out}/model.h5", "${out}/check.h5", pipeline/collocate/stages/synthesize.py, pipeline/collocate/theory/coordinates.py]
    outs: ["${out}/synthesize.h5"]
  gains:
    cmd: collocate gains --params params.yaml
    params: [targets, controller, gains]
    deps: ["${out}/synthesize.h5", pipeline/collocate/stages/gains.py, pipeline/collocate/control/certificate.py, pipeline/collocate/control/contract.py]
    outs: ["${out}/gains.h5"]
  simulate:
    cmd: collocate simulate --params params.yaml
    params: [simulation, baselines]
    deps: ["${out}/gains.h5", pipeline/collocate/stages/simulate.py, pipeline/collocate/sim/simulation.py, pipeline/collocate/control/laws.py,
           pipeline/collocate/sim/metrics.py]
    outs: ["${out}/simulate.h5"]
    metrics:
      - ${out}/metrics.json:
          cache: false
  plot:
    cmd: collocate plot --params params.yaml
    params: [plot]
    deps: ["${out}/simulate.h5", pipeline/collocate/stages/plot.py, pipeline/collocate/report/plots.py]
    outs: ["${out}/plot.h5", "${out}/figures"]
