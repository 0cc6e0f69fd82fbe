"""Results: rollout traces, rollout results, the campaign journal and summaries."""
