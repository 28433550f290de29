# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm, installed by
# `pip install "pipeline[workflow]"`). From the login node, in a folder on the shared file system:
#
#     snakemake -s workflows/Snakefile --profile workflows/profiles/slurm \
#         --config 'experiments=[EXP1,EXP2]' out=DIR
#
# Each sequence is one SLURM job of one core; its memory (mem_mb) and time
# (runtime) are computed per sequence in the Snakefile from the size of its
# stacks (pipeline/run/workflow.py, fitted to the README's scaling table, with
# a margin) and doubled when a job is retried. The reports run on the login
# node (local rules).
executor: slurm
jobs: 100            # jobs queued at once
retries: 1           # one retry, with twice the memory and time
latency-wait: 60     # seconds to wait for a finished job's files on a shared file system
rerun-incomplete: true
printshellcmds: true
default-resources:
  cpus_per_task: 1
  # slurm_account: "my_account"     # if your cluster requires one
  # slurm_partition: "normal"       # otherwise the cluster's default partition
