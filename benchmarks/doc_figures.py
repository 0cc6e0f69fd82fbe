"""Regenerate the figures the docs embed (docs/img/): the report of the default campaign with
two workers (reproducible bit for bit; the worker count is fixed so that a machine with more
CPUs draws the same figures) and a frame of the default rollout's video.

    python benchmarks/doc_figures.py                       # campaign (~30 s), report, frame
    python benchmarks/doc_figures.py --run outputs/doc_campaign   # reuse a finished campaign

Steps: ``morti-lab executor.workers=2 hydra.run.dir=<run>`` (skipped when ``<run>`` already has
campaign.json), ``morti-lab task=report task.run=<run>``, the report's PNGs copied into
``--out``; then ``morti-lab task=rollout task.render=true`` and the frame nearest
``--frame-s`` extracted as rollout_frame.png. A PNG over ``--max-kb`` is stored with a
256-colour palette. outputs/ is never committed; docs/img/ is.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

FIGURES = (
    "fig4a_cpg_trajectories", "fig4b_reflex_activity", "figS3_footfall", "fig5a_reward",
    "fig5b_reward_terms", "fig6_normalized_torque", "feedback_over_rollouts",
)
"""The report's figures (docs/report.md's table of task=report's files)."""
FRAME = "rollout_frame.png"


def morti_lab(*overrides: str) -> None:
    """Run ``morti-lab`` (beside this interpreter, else on PATH) with ``overrides``, stopping
    on a failure."""
    beside = Path(sys.executable).parent / "morti-lab"
    command = [str(beside) if beside.is_file() else "morti-lab", *overrides]
    print("+ morti-lab " + " ".join(overrides), flush=True)
    subprocess.run(command, check=True)


def store_png(source: Path, target: Path, max_kb: float) -> int:
    """Copy ``source`` to ``target``, palette-compressed when it is over ``max_kb``; its size."""
    from PIL import Image

    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    if target.stat().st_size > max_kb * 1000:
        with Image.open(source) as image:
            image.convert("RGB").quantize(colors=256).save(target, optimize=True)
    return target.stat().st_size


def extract_frame(video: Path, time_s: float, fps: int, target: Path) -> None:
    """Write the frame of ``video`` at about ``time_s`` simulated seconds as a PNG."""
    import imageio.v2 as imageio

    wanted = round(time_s * fps)
    with imageio.get_reader(video) as reader:
        for index, frame in enumerate(reader):
            if index == wanted:
                imageio.imwrite(target, frame)
                return
    raise SystemExit(f"{video}: no frame {wanted} (t = {time_s} s)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("outputs/doc_campaign"),
                        help="campaign directory (run with 2 workers into it unless finished)")
    parser.add_argument("--rollout", type=Path, default=Path("outputs/doc_rollout"),
                        help="run directory of the rendered default rollout")
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="where PNGs go")
    parser.add_argument("--frame-s", type=float, default=10.54,
                        help="simulated time of the video frame (10.54 s: an early toe-off)")
    parser.add_argument("--max-kb", type=float, default=150.0, help="largest PNG kept as is")
    parser.add_argument("--no-frame", action="store_true", help="skip the video frame")
    args = parser.parse_args(argv)

    if not (args.run / "campaign.json").is_file():
        morti_lab("executor.workers=2", f"hydra.run.dir={args.run}")
    morti_lab("task=report", f"task.run={args.run}")
    for name in FIGURES:
        size = store_png(args.run / f"{name}.png", args.out / f"{name}.png", args.max_kb)
        print(f"{args.out / name}.png  {size / 1000:.0f} kB")
    if not args.no_frame:
        fps = 30
        morti_lab("task=rollout", "task.render=true", f"task.render_fps={fps}",
                  f"hydra.run.dir={args.rollout}")
        raw = args.rollout / FRAME
        extract_frame(args.rollout / "rollout.mp4", args.frame_s, fps, raw)
        size = store_png(raw, args.out / FRAME, args.max_kb)
        print(f"{args.out / FRAME}  {size / 1000:.0f} kB")


if __name__ == "__main__":
    main()
