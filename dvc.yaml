# The default experiment (Sec. VII: soft arm, P-satI-D in y against the q-space PD+) as a dvc pipeline.
# params.yaml is conf/ composed by hydra (dvc does it on `dvc exp run`, see .dvc/config [hydra]);
# every stage command reads it (`--params`), so `dvc exp run -S controller.k_i=1000` reaches the program.
# `dvc repro` runs what is out of date; a second `dvc repro` does nothing; `dvc metrics show` prints
# metrics.json. Each command recomputes its own artifact and reuses the (current) upstream ones.
# Every stage depends on the whole package (pipeline/collocate, cli, conf) rather than on a hand-kept list
# of modules, which went out of date; the runner itself also recomputes an artifact whose recorded
# code_version (package version + hash of the sources) differs from the running code's.
vars:
  - out: outputs/soft_arm

stages:
  model:
    cmd: collocate model --params params.yaml
    params: [system]
    deps: [pipeline/collocate, cli, conf]
    outs: ["${out}/model.h5"]
  check:
    cmd: collocate check --params params.yaml
    params: [check]
    deps: ["${out}/model.h5", pipeline/collocate, cli, conf]
    outs: ["${out}/check.h5"]
  synthesize:
    cmd: collocate synthesize --params params.yaml
    params: [synthesize]
    deps: ["${out}/model.h5", "${out}/check.h5", pipeline/collocate, cli, conf]
    outs: ["${out}/synthesize.h5"]
  gains:
    cmd: collocate gains --params params.yaml
    params: [targets, controller, gains]
    deps: ["${out}/synthesize.h5", pipeline/collocate, cli, conf]
    outs: ["${out}/gains.h5"]
  simulate:
    cmd: collocate simulate --params params.yaml
    params: [simulation, baselines]
    deps: ["${out}/gains.h5", pipeline/collocate, cli, conf]
    outs: ["${out}/simulate.h5"]
    metrics:
      - ${out}/metrics.json:
          cache: false
  plot:
    cmd: collocate plot --params params.yaml
    params: [plot]
    deps: ["${out}/simulate.h5", pipeline/collocate, cli, conf]
    outs: ["${out}/plot.h5", "${out}/figures"]
