"""``task=gap``: the rig's non-idealities switched on alone and all but one, each one's share of
the gap between the ideal model and the twin (docs/sim2real.md, "What explains the gap")."""

from __future__ import annotations

import csv
import math
import subprocess
from types import SimpleNamespace

import pytest
from conftest import morti_lab_command, plain_run

from morti_lab.robots.rig import NON_IDEALITIES, RigConfig, non_idealities_on, with_only
from morti_lab.run_spec import validate_run
from morti_lab.tasks.gap import (
    ALL_BUT_ONE,
    ALONE,
    IDEAL,
    TWIN,
    Variant,
    gap_rows,
    share,
    table_lines,
    variants,
)

TWIN_ON = ["backlash", "joint_friction", "rail_friction", "contact_loss", "sensor_latency"]


def morti_lab(tmp_path, *overrides: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return morti_lab_command(tmp_path, *overrides, timeout=timeout)


# --- the non-idealities ---------------------------------------------------------------------


def test_every_rig_key_belongs_to_exactly_one_non_ideality():
    keys = [key for group in NON_IDEALITIES.values() for key in group]
    assert sorted(keys) == sorted(RigConfig.__dataclass_fields__)


def test_the_twins_non_idealities_are_the_calibrated_ones():
    rig = plain_run("robot=morti_rig")["robot"]["rig"]
    assert non_idealities_on(rig) == TWIN_ON
    assert non_idealities_on(plain_run("robot=morti")["robot"]["rig"]) == []


def test_with_only_keeps_a_non_idealitys_keys_together_and_zeroes_the_rest():
    rig = plain_run("robot=morti_rig")["robot"]["rig"]
    alone = with_only(rig, ["contact_loss"])
    assert alone["contact_loss_rate_hz"] == rig["contact_loss_rate_hz"] > 0
    assert alone["contact_loss_s"] == rig["contact_loss_s"] > 0
    assert non_idealities_on(alone) == ["contact_loss"]
    assert alone.keys() == rig.keys()
    assert isinstance(alone["sensor_latency_ticks"], int)
    RigConfig(**alone)  # still a valid rig
    assert non_idealities_on(with_only(rig, [])) == []
    with pytest.raises(ValueError, match="unknown non-ideality 'friction'"):
        with_only(rig, ["friction"])


def test_the_variants_are_ideal_twin_each_alone_and_all_but_each():
    rows = variants(["a", "b", "c"])
    assert [(v.kind, v.non_ideality, v.on) for v in rows] == [
        (IDEAL, "", ()), (TWIN, "", ("a", "b", "c")),
        (ALONE, "a", ("a",)), (ALONE, "b", ("b",)), (ALONE, "c", ("c",)),
        (ALL_BUT_ONE, "a", ("b", "c")), (ALL_BUT_ONE, "b", ("a", "c")),
        (ALL_BUT_ONE, "c", ("a", "b")),
    ]


# --- the shares -----------------------------------------------------------------------------


def test_shares_follow_the_definitions():
    alone, left_out = Variant(ALONE, "a", ("a",)), Variant(ALL_BUT_ONE, "a", ("b",))
    assert share(alone, 1.5, 1.0, 3.0) == pytest.approx(0.25)  # (alone − ideal)/(twin − ideal)
    assert share(left_out, 1.5, 1.0, 3.0) == pytest.approx(0.75)  # (twin − all but)/(twin − ideal)
    assert math.isnan(share(alone, 1.5, 1.0, 1.0))  # no gap in that term
    assert math.isnan(share(Variant(TWIN, "", ("a",)), 3.0, 1.0, 3.0))


def result(cost: float, failed: bool = False, **terms: float) -> SimpleNamespace:
    return SimpleNamespace(cost=cost, failed=failed, terms=terms)


def test_gap_rows_average_the_walking_seeds_and_share_the_gap():
    measured = [
        (Variant(IDEAL, "", ()), [result(2.0, distance=1.0, feedback=0.1)] * 2),
        (Variant(TWIN, "", ("a", "b")),
         [result(3.0, distance=2.0, feedback=0.4), result(3.4, distance=2.4, feedback=0.4)]),
        (Variant(ALONE, "a", ("a",)),
         [result(2.5, distance=1.6, feedback=0.2), result(100.0, failed=True)]),
        (Variant(ALONE, "b", ("b",)), [result(2.1, distance=1.1, feedback=0.3)] * 2),
        (Variant(ALL_BUT_ONE, "a", ("b",)), [result(2.1, distance=1.1, feedback=0.3)] * 2),
        (Variant(ALL_BUT_ONE, "b", ("a",)), [result(2.5, distance=1.6, feedback=0.2)] * 2),
    ]
    rows = gap_rows(measured)
    by = {(r["kind"], r["non_ideality"]): r for r in rows}
    assert by[(TWIN, "")]["term_distance"] == pytest.approx(2.2)
    assert by[(ALONE, "a")]["walked"] == 1 and by[(ALONE, "a")]["rollouts"] == 2
    assert by[(ALONE, "a")]["cost"] == pytest.approx(2.5)  # the fall is not averaged in
    assert by[(ALONE, "a")]["share_distance"] == pytest.approx(0.5)  # (1.6 − 1.0)/(2.2 − 1.0)
    assert by[(ALL_BUT_ONE, "a")]["share_distance"] == pytest.approx(1.1 / 1.2)  # (2.2 − 1.1)/1.2
    assert by[(ALONE, "b")]["share_feedback"] == pytest.approx(2 / 3)
    assert math.isnan(by[(IDEAL, "")]["share_distance"])
    text = "\n".join(table_lines(rows))
    assert "alone: a" in text and "all but: b" in text and "50 | 92" in text


# --- the task -------------------------------------------------------------------------------


def test_the_paper_gap_experiment_is_the_twin_at_the_hardware_parameters():
    run = plain_run("experiment=paper_gap")
    validate_run(run)
    hardware = plain_run("experiment=paper_hardware")
    assert run["task"]["name"] == "gap" and run["task"]["seeds"] == [0, 1, 2]
    assert run["robot"] == hardware["robot"] and run["params"] == hardware["params"]


def test_the_gap_of_the_ideal_model_is_refused_with_the_key(tmp_path):
    done = morti_lab(tmp_path, "task=gap", "robot=morti", f"hydra.run.dir={tmp_path / 'run'}")
    assert done.returncode != 0
    assert "robot.rig" in done.stderr and "robot=morti_rig" in done.stderr
    assert not (tmp_path / "run" / "gap.csv").exists()


def read_gap(path) -> dict[tuple[str, str], dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        return {(r["kind"], r["non_ideality"]): r for r in csv.DictReader(handle)}


@pytest.mark.slow
def test_one_non_ideality_explains_its_whole_gap(tmp_path):
    """With the rail's friction the only one on, alone is the twin and all but it the ideal
    model: its share of every term with a gap is 1 both ways."""
    run_dir = tmp_path / "gap"
    done = morti_lab(tmp_path, "task=gap", "robot.rig.rail_friction_n=2.7", "task.seeds=[0]",
                     "rollout.entrainment_s=2", "rollout.evaluation_s=2",
                     f"hydra.run.dir={run_dir}")
    assert done.returncode == 0, done.stderr
    rows = read_gap(run_dir / "gap.csv")
    assert set(rows) == {(IDEAL, ""), (TWIN, ""), (ALONE, "rail_friction"),
                         (ALL_BUT_ONE, "rail_friction")}
    assert float(rows[(TWIN, "")]["term_distance"]) != float(rows[(IDEAL, "")]["term_distance"])
    for kind in (ALONE, ALL_BUT_ONE):
        assert float(rows[(kind, "rail_friction")]["share_distance"]) == pytest.approx(1.0)
    assert "share of each term's gap" in done.stdout


@pytest.mark.slow
def test_the_twins_gap_table_names_every_non_ideality(tmp_path):
    run_dir = tmp_path / "gap"
    done = morti_lab(tmp_path, "experiment=paper_gap", "task.seeds=[1]",
                     "rollout.entrainment_s=2", "rollout.evaluation_s=2",
                     f"hydra.run.dir={run_dir}")
    assert done.returncode == 0, done.stderr
    rows = read_gap(run_dir / "gap.csv")
    assert len(rows) == 2 + 2 * len(TWIN_ON)
    assert rows[(TWIN, "")]["on"] == "+".join(TWIN_ON)
    assert all(r["rollouts"] == "1" for r in rows.values())
    # the contact loss draws per seed: its alone rollouts are not the ideal model's
    assert rows[(ALONE, "contact_loss")]["term_contact"] != rows[(IDEAL, "")]["term_contact"]
