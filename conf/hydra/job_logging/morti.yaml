# A job's logging: Hydra's default (every INFO line in <run dir>/<job name>.log), with the
# console showing warnings and errors only; a campaign's INFO lines (a failed rollout, a
# rejected proposal) go to the log files and into the counts of its progress line.
defaults:
  - default  # Hydra's job logging: one format, a console handler and a file handler at INFO

handlers:
  console:
    level: WARNING  # the terminal's threshold; hydra.job_logging.handlers.console.level=INFO shows all
