# Workflow profile for a SLURM cluster (snakemake-executor-plugin-slurm, pinned in requirements-cluster.txt):
#   snakemake --workflow-profile profiles/slurm [--configfile config/quick.yaml]
# Every job is one sbatch submission. A rule's resources become its sbatch options: mem_mb -> --mem,
# runtime [min] -> -t, threads -> --cpus-per-task; resources gres (e.g. gpu:1) -> --gres, slurm_extra is
# passed through verbatim. Site settings (account, partition) go under default-resources as slurm_account
# and slurm_partition, or on the command line. GPU for the DNN jobs and a remote MLflow: docs/cluster.md.
executor: slurm
# At most this many jobs queued at once, and at most this many cores requested at once (also workflow.cores).
jobs: 64
cores: 64
rerun-incomplete: true
# A job shows its rule, files and reason, not its shell command (`-p` shows that too).
printshellcmds: false
show-failed-logs: true
keep-going: false
# Shared file systems show a finished job's outputs late.
latency-wait: 60
# A local `run:` job (settings_file's small JSON) runs in a thread of this process, not a second Snakemake.
force-use-threads: true
# For rules that do not set their own (every rule of this workflow does).
default-resources:
  mem_mb: 2000
  runtime: 30
# The DNN rules ask for workflow.cores threads: on a cluster, one node's worth instead.
set-threads:
  train_dnn_stack: 8
  train_dnn: 8
