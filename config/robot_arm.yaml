# The two-link robot arm (lpvkit.systems.robot_arm) through the whole workflow: its own data, sweep and MLflow experiment.
# An overlay: `snakemake --cores 2 --configfile config/robot_arm.yaml` merges it over config/config.yaml; its outputs go
# under results/robot_arm/ (the GPRV's stay in results/). docs/results-robot-arm.md reports this run.
system: robot_arm
results: results/robot_arm
embedding:
  region_samples: 20000
simulation:
  train_descents: 20          # excitation trajectories (simulation.excitation), 2,001 samples each
  validation_descents: 4
  excitation:
    duration: 20.0
    dt: 0.01
    hold: [0.2, 2.0]
dataset:
  pi_train_samples: 20000
  pi_validation_samples: 8000
sweep:
  # the paper's rows, pca-ls and the ẋ-weighted PCA re-fitted; dnn-xdot needs one position per entry (the arm shares two)
  methods: [pca, pca-ls, dnn, pca-xdot-ls]
  normalizations: [std, minmax, none]   # none: the raw Frobenius metric, where "DNN vs PCA" is decided differently
  n: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  regions: [hypercube]        # Θ̂'s hypercube only: the rotated boxes' conservatism is the GPRV study (docs/results.md)
  conservatism_max_n: 5       # Qhull at n = 6 took 140-410 s per map here (28,000 θ̂ rows), most of the run's time
dnn:
  protocol: fast
  # the per-epoch curves on 4,096-row subsamples instead of 16,384 (a third of the stack's time went to them);
  # the curves only watch the training, so every model is the same byte for byte
  settings: {monitor_samples: 4096}
evaluation:
  flight_n: [1, 2, 3, 5, 10]  # open-loop: each validation trajectory's currents replayed on the reduced arm from its initial state
  flight_overrun: 0.0         # the arm has no touchdown to wait for: a flight ends with its inputs (or at the rate limit)
  record_hz: 50.0
  figure_formats: [png]
mlflow:
  experiment: lpvkit-robot-arm
