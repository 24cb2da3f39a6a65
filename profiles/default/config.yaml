# Workflow profile picked up automatically by `snakemake` (local run on this machine).
cores: 2
rerun-incomplete: true
# A job shows its rule, files and reason, not its shell command (`-p` shows that too).
printshellcmds: false
show-failed-logs: true
keep-going: false
latency-wait: 5
