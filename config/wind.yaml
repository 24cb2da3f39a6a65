# The wind study (docs/results.md, "Wind: can it be left out of the scheduling?"): an overlay that turns it on.
# Over the default, `snakemake --cores 2 --configfile config/wind.yaml` adds to the default run's results/ the
# windy descents (the calm ones' scenarios flown in the §6 wind: results/wind/data/), their Π tables and the
# study (results/wind/study.json, study.csv, wind.png); nothing of the calm run changes. Over another config,
# name both: `--configfile config/quick.yaml config/wind.yaml` (then under results/quick/wind/).
wind_study:
  enabled: true
