# Smoke configuration: the whole pipeline in seconds; what the test suite runs.
# An overlay: `snakemake --cores 2 --configfile config/smoke.yaml` merges it over config/config.yaml, and
# every key it leaves out keeps that value (the schema's default, workflow/schemas/config.schema.yaml).
# Its outputs and MLflow store go under results/smoke/ (the tests write into temporary folders instead).
results: results/smoke
embedding:
  region_samples: 20000
simulation:
  train_descents: 2
  validation_descents: 1
  start_altitude: 300.0   # short descents from 300 m
  max_duration: 600.0
  programme:              # phases scaled down to fit a 300 m descent
    homing_duration: [5.0, 10.0]
    hold: [5.0, 15.0]
    spiral_duration: [10.0, 20.0]
    final_approach_altitude: [100.0, 150.0]
dataset:
  pi_train_samples: 5000
  pi_validation_samples: 2000
sweep:
  methods: [pca, pca-ls, dnn, pca-xdot-ls-ga]   # the paper's rows, pca-ls, and one new method through every stage
  n: [1, 2, 3]
  vertices: true
dnn:
  protocol: fast
  settings: {hidden: [64, 64]}
evaluation:
  figure_formats: [png]   # a PDF costs ~0.4 s more per figure; tests/test_plots.py checks the PDF writer itself
mlflow:
  experiment: lpvkit-gprv-smoke
control:
  cells: [pca-xdot-ls-ga/minmax/n3]   # one inner-loop controller through the workflow (docs/control.md), on the
                                      # default's one box, the hypercube: a second (min-volume) costs 8 s of a core
  trim_altitude: 200.0                # inside the smoke descents' 300 m
  step_seconds: 60.0
  landing:
    guidance: {home_radius: 300.0, final_altitude: 100.0}   # a 300 m descent
wind_study:                           # the wind study through every stage, on three methods (docs/results.md "Wind")
  enabled: true
  methods: [pca, pca-xdot-ls-ga, dnn]
  n: [1, 3]
  flight_n: [3]
