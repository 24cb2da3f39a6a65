# Quick configuration: the default's whole sweep on less data (8 descents, smaller Π tables, the fast DNN protocol).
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
dnn:
  protocol: fast
mlflow:
  experiment: lpvkit-gprv-quick
