"""Tasks: what a run does (each a ``task`` config choice). Importing this package registers them."""

from morti_lab.tasks import (  # noqa: F401
    bench,
    calibrate,
    campaign,
    compare,
    cpg,
    parity,
    pendulum,
    plugins,
    report,
    rollout,
)
