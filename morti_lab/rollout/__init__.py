"""One rollout, below the tasks: the compiled control loop (:mod:`.compiled`)."""
