# Rollouts as Ray tasks: a local Ray instance, or a cluster with executor.address (docs/campaign.md).
name: ray
address: null  # cluster to join ("auto" on a cluster node, "ray://head:10001"); null: start a local one
workers: null  # rollouts in flight (null: the cluster's CPUs / cpus_per_rollout)
cpus_per_rollout: 1.0  # CPUs Ray reserves for each rollout task
queued_ahead: 1  # proposals waiting beyond the running rollouts, so a worker that finishes starts the next at once (0: none)
