# Reproducible pipeline of the default analytic system: model -> check -> synthesize.
# `dvc repro` runs what is out of date; a second `dvc repro` does nothing.
# Each stage's command recomputes its own artifact and reuses the (current) upstream ones.
vars:
  - system: spring_mechanism

stages:
  model:
    cmd: collocate model system=${system}
    deps:
      - conf/config.yaml
      - conf/system/${system}.yaml
      - pipeline/stages/model.py
      - pipeline/systems
      - pipeline/system.py
      - pipeline/expressions.py
      - pipeline/lagrangian.py
    outs:
      - outputs/${system}/model.h5
  check:
    cmd: collocate check system=${system}
    deps:
      - outputs/${system}/model.h5
      - pipeline/stages/check.py
      - pipeline/integrability.py
      - pipeline/numeric.py
    outs:
      - outputs/${system}/check.h5
  synthesize:
    cmd: collocate synthesize system=${system}
    deps:
      - outputs/${system}/model.h5
      - outputs/${system}/check.h5
      - pipeline/stages/synthesize.py
      - pipeline/coordinates.py
    outs:
      - outputs/${system}/synthesize.h5
