"""The command line for the tests, started from a prepared process instead of a new interpreter.

A new ``python -m morti_lab.app`` spends about a second and a half before its first line of
work: the interpreter, the imports (Hydra, numba, MuJoCo) and loading the compiled kernels
from numba's cache. The suite starts the command line dozens of times, so this module keeps,
per test process and per environment, one *launcher*: a process started with that environment,
the package imported and MuJoCo's kernels loaded, which forks one child per command.
The child is then what a new interpreter would be at its first line: it takes the command's
working directory, environment, arguments (``sys.argv``), standard streams (files the caller
reads) and ``sys.path[0]``, and runs the module or script as ``__main__`` (``runpy``, as
``python -m`` and ``python script.py`` do), then exits with its status as the interpreter would
(its threads joined, ``atexit`` handlers run, streams flushed).

What a child cannot have of a new interpreter is what happened at import time; a launcher is
therefore started with the exact environment of the commands it serves (only pytest's own
``PYTEST_*`` variables may differ). A test that needs an interpreter of its own (an install, a
signal to the command, a blocked import) starts one with :mod:`subprocess` as before.

Run as a script, this module is the launcher: it reads one JSON request per line on its standard
input and answers, per request, the child's pid and then its exit status, a line each. With
``--warm <configuration> ...`` it compiles those configurations' kernels and ends (:func:`warm`;
the test session does so before its workers start).
"""

from __future__ import annotations

import atexit
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

OFF = "MORTI_LAB_TESTS_NEW_INTERPRETERS"
"""Set to 1, every command starts a new interpreter (:func:`subprocess.run`), as before."""
IGNORED = ("PYTEST_",)
"""Environment variables that may differ between a launcher and its commands."""
_LAUNCHERS: dict[tuple[tuple[str, str], ...], subprocess.Popen[bytes]] = {}


def run(args: list[str], cwd: str | Path | None = None, env: dict[str, str] | None = None,
        timeout: float | None = None) -> subprocess.CompletedProcess[str]:
    """``python <args>`` (``-m <module> ...`` or ``<script> ...``) in ``cwd`` with ``env``
    (this process's by default), as :func:`subprocess.run` with ``capture_output`` and
    ``text`` runs it, through a launcher of that environment; through :func:`subprocess.run`
    itself where there is no ``os.fork`` or :data:`OFF` is 1."""
    env = dict(os.environ if env is None else env)
    cwd = os.fspath(cwd) if cwd is not None else os.getcwd()
    if not hasattr(os, "fork") or os.environ.get(OFF) == "1":
        return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                              timeout=timeout, cwd=cwd, env=env)
    launcher = _launcher(env)
    with tempfile.TemporaryDirectory() as folder:
        out, err = Path(folder) / "out", Path(folder) / "err"
        request = {"args": args, "cwd": cwd, "env": env, "out": str(out), "err": str(err)}
        line = memoryview(json.dumps(request).encode() + b"\n")
        while line:  # an unbuffered pipe may take a long line in parts
            line = line[launcher.stdin.write(line):]
        pid = int(_answer(launcher, None))
        try:
            status = int(_answer(launcher, timeout))
        except subprocess.TimeoutExpired:
            os.kill(pid, signal.SIGKILL)
            _answer(launcher, None)
            raise subprocess.TimeoutExpired([sys.executable, *args], timeout or 0.0,
                                            out.read_text(), err.read_text()) from None
        return subprocess.CompletedProcess([sys.executable, *args], status,
                                           out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))


def _answer(launcher: subprocess.Popen[bytes], timeout: float | None) -> bytes:
    """The launcher's next line, within ``timeout`` s (its pipe is unbuffered: a line read
    leaves the next in the pipe, where ``select`` sees it)."""
    if timeout is not None and not select.select([launcher.stdout], [], [], timeout)[0]:
        raise subprocess.TimeoutExpired("launcher", timeout)
    line = launcher.stdout.readline()
    if not line:
        raise RuntimeError(f"the command launcher ended (status {launcher.poll()})")
    return line


def _launcher(env: dict[str, str]) -> subprocess.Popen[bytes]:
    """The running launcher of environment ``env`` (PYTEST_* aside), started if need be."""
    key = tuple(sorted((k, v) for k, v in env.items() if not k.startswith(IGNORED)))
    launcher = _LAUNCHERS.get(key)
    if launcher is None or launcher.poll() is not None:
        launcher = subprocess.Popen(
            [sys.executable, __file__], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, bufsize=0, env=env, cwd=tempfile.gettempdir())
        _LAUNCHERS[key] = launcher
    return launcher


@atexit.register
def _close() -> None:
    """Each launcher ends when its standard input does."""
    for launcher in _LAUNCHERS.values():
        if launcher.stdin:
            launcher.stdin.close()
        launcher.wait(timeout=30)


# The launcher's side.

def warm(configurations: list[str]) -> None:
    """Compile (or load from numba's cache) the kernels of each configuration, a
    comma-separated override list, by a very short rollout, one after the other (skipped where
    numba or MuJoCo is missing)."""
    import morti_lab.app  # noqa: F401  (what every command imports first)

    try:
        from hydra import compose, initialize_config_module
        from omegaconf import OmegaConf

        from morti_lab.tasks.doctor import warm_kernels

        for overrides in configurations:
            with initialize_config_module("morti_lab.conf", version_base="1.3"):
                cfg = compose("config", overrides=overrides.split(","))
            warm_kernels(OmegaConf.to_container(cfg, resolve=True))
    except ImportError:
        pass


def _child(request: dict[str, Any]) -> None:
    """In the forked child: become the command of ``request`` and run it; never returns."""
    status = 1
    try:
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        for fd, path, flags in ((0, os.devnull, os.O_RDONLY),
                                (1, request["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                                (2, request["err"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
            opened = os.open(path, flags, 0o644)
            os.dup2(opened, fd)
            os.close(opened)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", closefd=False, buffering=1, errors="backslashreplace")  # noqa: SIM115
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        status = _main(request["args"])
    except BaseException:
        traceback.print_exc()
    finally:
        from morti_lab.executors.base import exit_now  # streams flushed, then os._exit

        exit_now(status)


def _main(args: list[str]) -> int:
    """``python <args>`` from its first line: the module or script as ``__main__``; its exit
    status."""
    import runpy

    try:
        if args[0] == "-m":
            sys.argv = [args[1], *args[2:]]
            sys.path[0] = os.getcwd()
            sys.modules.pop(args[1], None)  # imported by the launcher, not yet by the command
            runpy.run_module(args[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = list(args)
            sys.path[0] = os.path.dirname(os.path.abspath(args[0]))
            runpy.run_path(args[0], run_name="__main__")
        status = 0
    except SystemExit as done:
        code = done.code
        if code is None or isinstance(code, int):
            status = code or 0
        else:
            print(code, file=sys.stderr)
            status = 1
    except BaseException:
        traceback.print_exc()
        status = 1
    import threading

    threading._shutdown()  # the interpreter's exit: non-daemon threads joined, then atexit
    atexit._run_exitfuncs()
    return status


def _serve() -> None:
    """One child per request line; its pid, then its exit status."""
    for line in sys.stdin:
        pid = os.fork()
        if pid == 0:
            _child(json.loads(line))
        print(pid, flush=True)
        _, status = os.waitpid(pid, 0)
        print(os.waitstatus_to_exitcode(status), flush=True)


if __name__ == "__main__":
    sys.path[0] = os.getcwd()  # as a command's: not this file's folder
    if sys.argv[1:2] == ["--warm"]:  # compile the kernels of the configurations given, and end
        warm(sys.argv[2:])
    else:  # the launcher: its commands' imports done and MuJoCo's kernels loaded
        warm(["backend=mujoco"])
        _serve()
