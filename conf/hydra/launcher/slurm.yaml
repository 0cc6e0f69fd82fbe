# Jobs of a multirun as a SLURM job array through hydra-submitit-launcher (`launchers` extra).
# Extends the plugin's `submitit_slurm` schema; every field of it can be overridden, e.g.
# `hydra.launcher.partition=gpu`. One job is one rollout or one campaign.
defaults:
  - submitit_slurm  # hydra-submitit-launcher's SLURM schema, completed below

timeout_min: 120  # wall-clock limit of one job, minutes (a 150-rollout campaign takes about an hour)
cpus_per_task: 4  # CPU cores per job; a campaign's process executor uses them for rollouts
tasks_per_node: 1  # one Hydra job per SLURM task
mem_gb: 8  # memory per job, GB
nodes: 1  # nodes per job
partition: null  # SLURM partition (sbatch --partition); null: the cluster's default
account: null  # SLURM account to charge (sbatch --account); null: the user's default
array_parallelism: 64  # most jobs of the array running at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j  # submitit's logs and pickles, per SLURM job
