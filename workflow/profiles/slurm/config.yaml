# Slurm through Snakemake 7's built-in executor (Debian 12 ships Snakemake 7.21):
#   snakemake -s workflow/Snakefile --profile workflow/profiles/slurm --config dataset=... out=...
# Each rule's threads become --cpus-per-task, resources.mem_mb --mem and resources.runtime
# (minutes) --time. Set your account and partition below (or with --default-resources).
slurm: true
jobs: 100
latency-wait: 60
keep-going: true
rerun-incomplete: true
printshellcmds: true
default-resources:
  - slurm_account=CHANGE_ME
  - slurm_partition=cpu
  - mem_mb=4000
  - runtime=30
set-threads:
  - reconstruct=8
  - region_features=8
