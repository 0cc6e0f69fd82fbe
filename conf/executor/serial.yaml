# One rollout at a time in the campaign's own process (no crash isolation; for debugging).
name: serial
