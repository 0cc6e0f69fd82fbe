# Local worker processes, each running one rollout at a time.
name: process
workers: null  # worker processes (null: one per CPU this process may use)
start_method: spawn  # how workers start: spawn or forkserver
queued_ahead: 1  # proposals waiting beyond the running rollouts, so a worker that finishes starts the next at once (0: none)
worker_nice: 19  # niceness added to each worker (0-19): the campaign's process, whose proposals they wait for, runs first when both want a core
