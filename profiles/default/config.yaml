# Workflow profile picked up automatically by `snakemake` (local run on this machine).
cores: 2
rerun-incomplete: true
# A job shows one line, its rule's message: what it makes, for which cell, and its log; not its files, reason or
# shell command. `-p` shows the command too; `--quiet host` (in place of this list) shows each job's reason,
# which a dry run otherwise sums up by rule.
printshellcmds: false
quiet: [reason]
show-failed-logs: true
keep-going: false
latency-wait: 5
# A `run:` job (settings_file's small JSON) runs in a thread of this process; without this, each spawns a whole
# second Snakemake that parses the workflow again (~6 s of a core per settings file).
force-use-threads: true
