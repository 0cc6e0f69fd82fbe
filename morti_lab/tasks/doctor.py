"""``task=doctor``: what this installation can run: the extras of morti-lab's own metadata, the
plugins, headless OpenGL for videos, the numba cache and the CPUs the executors use. Prints each
missing piece with the one command that installs it and writes doctor.json; missing pieces never
fail the run (it is a report)."""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import import_module, metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from morti_lab import registry
from morti_lab.config import ConfigError, check_range, defaults_from, to_container
from morti_lab.extras import EXTRAS, install_command
from morti_lab.kernel_cache import KERNEL_FILES, PACKAGE
from morti_lab.plots.video import DEBIAN_PACKAGES

DOCTOR_FILE = "doctor.json"
DISTRIBUTION = "morti-lab"
PLUGINS = {
    "hydra-morti-sweeper": "hydra/sweeper=morti: sweeps with morti-lab's optimisers",
    "morti-hardware": "backend=hardware, task=hardware_validation, task=sim2real",
    "morti-example-plugin": "an example extension: a gallop gait, a cost term, a reflex",
}
"""The distributions of ``plugins/`` and what each adds."""
VERSIONS = {"mujoco": "mujoco", "numba": "numba", "pybullet": "pybullet",
            "skopt": "scikit-optimize", "optuna": "optuna"}
"""Label -> distribution of the versions reported beside Python's and morti-lab's."""
BACKEND_KERNELS = {"mujoco_kernels": "mujoco", "pybullet_kernels": "pybullet",
                   "rig_kernels": "robot.rig"}
"""The kernel modules that serve one backend only; every other serves them all. The rig's
(``robot.rig``) serve only a rollout with its command or observation path on: no backend's
state counts them (a warm rollout of the defaults leaves them cold)."""
KERNEL_MODULES = {
    ".".join(("morti_lab", *path.relative_to(PACKAGE).with_suffix("").parts)):
        BACKEND_KERNELS.get(path.stem) for path in KERNEL_FILES
}
"""The modules of ``@njit(cache=True)`` kernels (:data:`morti_lab.kernel_cache.KERNEL_FILES`)
-> the backend they serve (None: every one)."""
WARM_COMMAND = "morti-lab task=doctor task.warm=true"
WARM_ROLLOUT_S = 0.1
"""s of entrainment and of evaluation in the rollout of ``task.warm``."""
GL_PROBE = """\
import json, mujoco
from morti_lab.plots.video import OffscreenRenderer, gl_backend
backend = gl_backend()
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
renderer = OffscreenRenderer(model, 64, 48, track_body=0)
frame = renderer.render(mujoco.MjData(model))
renderer.close()
print(json.dumps({"backend": backend, "frame": list(frame.shape)}))
"""
"""What ``task.render`` does, on a tiny model: choose the GL backend, render one frame."""


@dataclass(frozen=True)
@defaults_from("task/doctor.yaml")
class DoctorOptions:
    warm: bool  # first compile the numba kernels with a very short rollout on the run's backend
    gl_timeout_s: float  # s the OpenGL probe may take before it counts as failed

    def __post_init__(self) -> None:
        check_range(self, "gl_timeout_s", 1.0, 600.0)


def installed_version(distribution: str) -> str | None:
    """The installed version of ``distribution``, or None."""
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _requirement_row(requirement: Requirement, extra: str) -> dict[str, Any]:
    """One package an extra requires: wanted version, installed version, status."""
    row = {"name": requirement.name, "wants": str(requirement.specifier), "version": None}
    if not requirement.marker.evaluate({"extra": extra}):
        return {**row, "status": f"not for Python {platform.python_version()}"}
    version = installed_version(requirement.name)
    if version is None:
        return {**row, "status": "missing"}
    wrong = requirement.specifier and not requirement.specifier.contains(version,
                                                                          prereleases=True)
    return {**row, "version": version, "status": f"needs {requirement.specifier}" if wrong
            else "installed"}


def extras_report() -> list[dict[str, Any]]:
    """Every extra of morti-lab's installed metadata (``Provides-Extra``) with the packages its
    ``Requires-Dist`` lines name, the extras it includes and, unless installed, its command."""
    try:
        found = metadata.metadata(DISTRIBUTION)
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return []
    names = found.get_all("Provides-Extra") or []
    lines = [Requirement(line) for line in found.get_all("Requires-Dist") or []]
    rows: dict[str, dict[str, Any]] = {}
    for extra in names:
        mine = [r for r in lines if r.marker is not None and f'extra == "{extra}"' in str(r.marker)]
        itself = [r for r in mine if canonicalize_name(r.name) == DISTRIBUTION]  # [all], [gp]
        rows[extra] = {
            "extra": extra,
            "requirements": [_requirement_row(r, extra) for r in mine if r not in itself],
            "includes": sorted({included for r in itself for included in r.extras}),
        }
    for extra in names:
        rows[extra]["installed"] = _extra_installed(rows, extra)
        rows[extra]["install"] = None if rows[extra]["installed"] else install_command(extra)
    return list(rows.values())


def _satisfied(requirement: dict[str, Any]) -> bool:
    """Whether a requirement row needs nothing installed."""
    return requirement["status"] == "installed" or requirement["status"].startswith("not for")


def _extra_installed(rows: dict[str, dict[str, Any]], extra: str) -> bool:
    row = rows[extra]
    return (all(_satisfied(r) for r in row["requirements"])
            and all(_extra_installed(rows, e) for e in row["includes"] if e in rows))


def plugins_report() -> list[dict[str, Any]]:
    """Each distribution of ``plugins/``: its version, or the command that installs it."""
    rows = []
    for name, adds in PLUGINS.items():
        version = installed_version(name)
        rows.append({"plugin": name, "adds": adds, "version": version,
                     "install": None if version else f"pip install ./plugins/{name}"})
    return rows


def versions() -> dict[str, str | None]:
    """Python's, morti-lab's and the simulators' and optimisers' versions (None: missing)."""
    found = {"python": platform.python_version(), DISTRIBUTION: installed_version(DISTRIBUTION)}
    return {**found, **{label: installed_version(name) for label, name in VERSIONS.items()}}


def probe_opengl(timeout_s: float, code: str = GL_PROBE) -> dict[str, Any]:
    """Whether offscreen rendering works, tried in a subprocess (a crash or a hang there cannot
    take this process down): ``ok``, the GL ``backend`` (``MUJOCO_GL``), a ``detail`` and,
    unless ok, the command that installs what is missing."""
    if installed_version("mujoco") is None:
        return {"ok": False, "backend": None, "detail": "needs the extra [mujoco]",
                "install": install_command("mujoco")}
    failed = {"ok": False, "backend": os.environ.get("MUJOCO_GL"),
              "install": f"apt-get install {DEBIAN_PACKAGES}"}
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {**failed, "detail": f"the probe did not finish in {timeout_s:g} s"}
    if done.returncode != 0:
        errors = done.stderr.strip().splitlines()
        detail = errors[-1] if errors else f"the probe ended with exit status {done.returncode}"
        if done.returncode < 0:
            detail = f"the probe crashed (signal {-done.returncode}): {detail}"
        module = re.search(r"No module named '(\w+)", detail)
        if module and module.group(1) in EXTRAS:  # a broken install of an extra, not of GL
            failed["install"] = install_command(EXTRAS[module.group(1)])
        return {**failed, "detail": detail}
    found = json.loads(done.stdout.strip().splitlines()[-1])
    return {"ok": True, "backend": found["backend"], "detail": "rendered a frame",
            "install": None}


def kernel_state(dispatcher: Any) -> str:
    """``warm`` (numba would load a cached entry), ``stale`` (an index it would not load: the
    source changed, another numba or another CPU), ``cold`` (no index) or ``not cached``
    (compiled without ``cache=True``), as numba's own cache of ``dispatcher`` computes it;
    ``unknown`` where this numba's cache lacks the parts asked."""
    cache = dispatcher._cache
    index = getattr(cache, "_cache_file", None)
    if index is None:
        return "not cached"
    try:
        codegen = dispatcher.targetctx.codegen()
        for key, data_name in index._load_index().items():
            if cache._index_key(key[0], codegen) == key and Path(
                    index._data_path(data_name)).is_file():
                return "warm"
        return "stale" if Path(index._index_path).is_file() else "cold"
    except AttributeError:
        return "unknown"


def module_kernels(module: ModuleType) -> dict[str, str]:
    """The state (:func:`kernel_state`) of each numba kernel defined in ``module``."""
    from numba.core.dispatcher import Dispatcher

    return {name: kernel_state(kernel) for name, kernel in vars(module).items()
            if isinstance(kernel, Dispatcher) and kernel.py_func.__module__ == module.__name__}


def module_state(kernels: dict[str, str]) -> str:
    """A module's kernels together: ``unknown`` or ``stale`` if one is, else ``warm`` if one
    has an entry (a rollout compiles those it calls; the others serve other loops), else
    ``cold``."""
    states = set(kernels.values())
    return next((state for state in ("unknown", "stale", "warm") if state in states), "cold")


def numba_cache_report(backend: str, modules: dict[str, str | None] = KERNEL_MODULES
                       ) -> dict[str, Any]:
    """The numba cache of every kernel module, and whether a rollout on ``backend`` starts
    without compiling (``state``), with the command that warms it when not."""
    try:
        import numba
    except ImportError:
        return {"state": "no numba", "install": install_command("compiled"),
                "detail": "control.engine=compiled runs the slower python engine"}
    if numba.config.DISABLE_JIT:
        return {"state": "disabled", "install": None, "detail": "NUMBA_DISABLE_JIT is set"}
    rows = {name: module_kernels(import_module(name)) for name in modules}
    used = {module_state(rows[name]) for name, serves in modules.items()
            if serves in (None, backend)}
    state = next((state for state in ("unknown", "stale", "cold") if state in used), "warm")
    command = WARM_COMMAND if backend == "mujoco" else f"{WARM_COMMAND} backend={backend}"
    detail = {"warm": f"a rollout on backend={backend} loads the compiled kernels",
              "cold": "the first rollout compiles the kernels (a few seconds per process)",
              "stale": "kernel sources or numba changed: the first rollout compiles again",
              "unknown": f"numba {numba.__version__} keeps its cache in a way not known here"
              }[state]
    return {"state": state, "backend": backend, "detail": detail, "modules": rows,
            "install": None if state in ("warm", "unknown") else command}


def warm_kernels(cfg: dict[str, Any]) -> str:
    """Compile the kernels a rollout of ``cfg`` calls, by a very short rollout; what happened."""
    from morti_lab.rollout import controller_for, setup_for, simulate

    short = {**cfg, "rollout": {**cfg["rollout"], "entrainment_s": WARM_ROLLOUT_S,
                                "evaluation_s": WARM_ROLLOUT_S}}
    start = time.perf_counter()
    try:
        setup = setup_for(short)
        params = setup.spec.params
        simulate(setup, controller_for(setup, params), setup.spec.seed, params.frequency)
    except (ConfigError, ImportError) as error:
        return f"not warmed: {error}"
    return f"a {2 * WARM_ROLLOUT_S:g} s rollout ran in {time.perf_counter() - start:.1f} s"


def cpu_report(spec: Any, cfg: dict[str, Any]) -> dict[str, Any]:
    """The CPUs this process may use (its affinity), the machine's cores and how many rollouts
    the run's executor runs at once (None: Ray decides from its cluster)."""
    from morti_lab.executors.base import exclusive_workers
    from morti_lab.executors.process import available_cpus

    available, executor = available_cpus(), spec.executor.name
    workers = getattr(spec.executor.options, "workers", None)
    if executor == "serial":
        workers = 1
    elif executor == "process":
        workers = exclusive_workers(cfg, workers, available)
    return {"executor": executor, "workers": workers, "available_cpus": available,
            "machine_cores": os.cpu_count()}


def missing_pieces(report: dict[str, Any]) -> list[dict[str, str]]:
    """(piece, install) for each missing piece. An extra missing only through the extras it
    includes is left out: their own lines install it."""
    found = [(f"extra [{row['extra']}]", row["install"]) for row in report["extras"]
             if not all(_satisfied(r) for r in row["requirements"])]
    found += [(f"plugin {row['plugin']}", row["install"]) for row in report["plugins"]
              if row["install"]]
    if report["opengl"]["install"]:
        found.append(("headless OpenGL (videos)", report["opengl"]["install"]))
    if report["numba_cache"]["install"]:
        found.append((f"numba cache ({report['numba_cache']['state']})",
                      report["numba_cache"]["install"]))
    return [{"piece": piece, "install": command} for piece, command in found]


def report_lines(report: dict[str, Any]) -> list[str]:
    """The report for a person: one line a topic, then what is missing and how to install it."""
    versions_ = report["versions"]
    others = ", ".join(f"{label} {versions_[label] or 'missing'}" for label in VERSIONS)
    lines = [f"morti-lab {versions_[DISTRIBUTION]} on Python {versions_['python']}; {others}",
             "extras:"]
    width = max((len(row["extra"]) for row in report["extras"]), default=0)
    for row in report["extras"]:
        parts = [f"[{e}]" for e in row["includes"]] + [
            f"{r['name']} {r['version']}" if r["status"] == "installed"
            else f"{r['name']} ({r['status']})" for r in row["requirements"]]
        status = "ok" if row["installed"] else "missing"
        lines.append(f"  {row['extra']:<{width}}  {status:<7}  {', '.join(parts)}")
    lines.append("plugins:")
    width = max(len(row["plugin"]) for row in report["plugins"])
    for row in report["plugins"]:
        lines.append(f"  {row['plugin']:<{width}}  {row['version'] or 'missing':<7}  "
                     f"{row['adds']}")
    gl = report["opengl"]
    backend = f", MUJOCO_GL={gl['backend']}" if gl["backend"] else ""
    lines.append(f"videos (headless OpenGL): {'ok' if gl['ok'] else 'not working'}{backend}: "
                 f"{gl['detail']}")
    cache = report["numba_cache"]
    warmed = f" (task.warm: {cache['warmed']})" if "warmed" in cache else ""
    kernels = [state for row in cache.get("modules", {}).values() for state in row.values()]
    counted = f" ({kernels.count('warm')} of {len(kernels)} kernels cached)" if kernels else ""
    lines.append(f"numba cache: {cache['state']}{counted}: {cache['detail']}{warmed}")
    cpus = report["cpus"]
    workers = (f"{cpus['workers']} rollout(s)" if cpus["workers"] is not None
               else "one rollout per executor.cpus_per_rollout of Ray's CPUs")
    lines.append(f"CPUs: executor={cpus['executor']} runs {workers} at once; this "
                 f"process may use {cpus['available_cpus']} of the machine's "
                 f"{cpus['machine_cores']} cores")
    if report["missing"]:
        lines.append("missing (one command each):")
        width = max(len(row["piece"]) for row in report["missing"])
        lines += [f"  {row['piece']:<{width}}  {row['install']}" for row in report["missing"]]
    else:
        lines.append("nothing missing")
    return lines


@registry.register("task", "doctor", schema=DoctorOptions)
def run_doctor(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Print what this installation can run, and how to install what is missing; write
    doctor.json."""
    options: DoctorOptions = spec.task.options
    values = to_container(cfg)
    warmed = warm_kernels(values) if options.warm else None
    report: dict[str, Any] = {
        "versions": versions(),
        "extras": extras_report(),
        "plugins": plugins_report(),
        "opengl": probe_opengl(options.gl_timeout_s),
        "numba_cache": numba_cache_report(spec.backend.name),
        "cpus": cpu_report(spec, values),
    }
    if warmed is not None:
        report["numba_cache"]["warmed"] = warmed
    report["missing"] = missing_pieces(report)
    for line in report_lines(report):
        print(line)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / DOCTOR_FILE
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"-> {path}")
