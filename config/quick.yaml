# Quick configuration: the default's sweep on less data (8 descents, smaller Π tables, the fast DNN protocols, no dnn-tdk).
# An overlay: `snakemake --cores 2 --configfile config/quick.yaml` merges it over config/config.yaml, and
# every key it leaves out keeps that value (the schema's default, workflow/schemas/config.schema.yaml).
# Its outputs and MLflow store go under results/quick/: name the config in every later command (README).
results: results/quick
simulation:
  train_descents: 6
  validation_descents: 2
dataset:
  pi_train_samples: 200000
  pi_validation_samples: 100000
sweep:
  # the default's methods, its ẋ-loss DNN on the fast protocol too: dnn-xdot's own preset is the paper's 200
  # epochs at batch 128, 90 min per stack job on these 200,000 rows; dnn-tdk left out (its 20 cells, 20 epochs at
  # batch 128, would be a third stack of ~6 min on both cores): add it here to see it
  methods: [pca, pca-ls, dnn, pca-xdot, pca-xdot-ls, pca-xdot-trim, pca-td, pca-td-ls, pca-tdk-ls, pca-ga, pca-ls-ga, pca-xdot-ga, pca-xdot-ls-ga, pca-tdkb-ls-ga, pca-tdkbt-ls-ga, dnn-fast-xdot]
  # the conservatism up to n = 4: the hulls of n = 5 and 6 (Qhull on 10^5 and 2·10^4 θ̂ rows, 10-36 s per map)
  # were 483 of the 845 job-seconds of quick's boxes and 18 % of the whole run (2026-12-24); the default keeps 6
  conservatism_max_n: 4
dnn:
  protocol: fast
mlflow:
  experiment: lpvkit-gprv-quick
