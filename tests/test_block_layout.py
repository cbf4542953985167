"""The block's description, layout and figures, without planning.

Zones and throughput are checked against values worked out by hand for small made-up
configurations; the layout against invariants every block must keep (each fruit in one zone,
the fruits on the tree only ever shrinking along the driving order).
"""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import InvalidInput
from planning.block.figures import block_figures
from planning.block.layout import Row, block_tasks, plan_rows, row_seed, zones_of
from planning.block.spec import BlockSpec, block_from_dict, load_block
from planning.scene import Fruit, Scene


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"rows": 2, "tres_per_row": 3}, r"block key.*tres_per_row.*trees_per_row"),
        ({"tree_spacing": -1.5}, r"tree_spacing.*-1\.5.*> 0"),
        ({"row_spacing": 0}, r"row_spacing"),
        ({"trees_per_row": 0}, r"trees_per_row.*0.*>= 1"),
        ({"rows": 1.5}, r"rows"),
        ({"platform_speed": -0.2}, r"platform_speed"),
        ({"base_height": 7}, r"base_height"),
        ({"drop": [0.1, 0.2]}, r"drop"),
        ({"gripper": {"lenght": 0.2}}, r"gripper.*lenght.*length"),
    ],
)
def test_bad_block_settings_name_the_field(data, match):
    with pytest.raises(InvalidInput, match=match):
        block_from_dict(data)


def test_block_files(tmp_path):
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(InvalidInput, match="empty"):
        load_block(tmp_path / "empty.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(InvalidInput, match="mapping"):
        load_block(tmp_path / "list.yaml")
    with pytest.raises(InvalidInput, match="folder holding scene files"):
        load_block(_empty_dir(tmp_path))
    with pytest.raises(InvalidInput, match="block YAML file or a folder"):
        load_block(tmp_path / "missing.yaml")
    (tmp_path / "ok.yaml").write_text("rows: 3\ntrees_per_row: 2\ndrop: [-0.45, 0, 0.1]\n")
    spec = load_block(tmp_path / "ok.yaml")
    assert (spec.rows, spec.trees_per_row, spec.drop) == (3, 2, (-0.45, 0, 0.1))
    assert spec.digest() != BlockSpec(rows=3, trees_per_row=2).digest()


def _empty_dir(tmp_path):
    d = tmp_path / "scenes"
    d.mkdir()
    return d


def test_zones_by_hand():
    # stops at y = 0 and y = 1 (shoulder 0.1625 m above the base), reach shell 0.3-0.75 m
    stops = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    s = 0.1625
    points = np.array(
        [
            [0.5, 0.4, s],  # 0.64 m from stop 0, 0.78 m from stop 1: stop 0 only
            [0.3, 0.45, s],  # in both (0.54, 0.62 m): nearer stop 0
            [0.0, 0.55, s + 0.5],  # in both (0.74, 0.67 m): nearer stop 1 horizontally
            [0.72, 0.4, s],  # stop 0: 0.824 m, stop 1: 0.937 m: neither; nearest is stop 0
            [0.0, 0.28, s],  # inside stop 0's inner radius (0.28 m), 0.72 m from stop 1
        ]
    )
    zone, reach = zones_of(points, stops, (0.3, 0.75), s)
    assert zone.tolist() == [0, 0, 1, 0, 1]
    assert reach.tolist() == [True, True, True, False, True]


@pytest.fixture(scope="module")
def layout():
    spec = BlockSpec(rows=2, trees_per_row=3, fruits_per_tree=6, seed=4)
    return spec, plan_rows(spec)


def test_layout_invariants(layout):
    spec, rows = layout
    tasks = block_tasks(spec, rows, execute_every=2)
    assert [t.index for t in tasks] == list(range(len(tasks)))
    assert [t.execute for t in tasks] == [k % 2 == 0 for k in range(len(tasks))]
    assert row_seed(spec.seed, 0) != row_seed(spec.seed, 1)
    for row in rows:
        ys = [s.p_WB[1] for s in row.stops]
        # serpentine: even rows driven toward +y, odd rows toward -y
        assert ys == sorted(ys, reverse=bool(row.index % 2))
        assert len(row.zones) == len(row.world.fruits)
        assert set(row.zones.tolist()) <= set(range(len(row.stops)))
        mine = [t for t in tasks if t.row == row.index]
        ids = [f.id for f in row.world.fruits]
        for k, task in enumerate(mine):
            # the fruits on the tree shrink along the driving order, and a stop's own
            # fruits (its zone) are all still there when it is reached
            if k + 1 < len(mine):
                assert set(mine[k + 1].remaining) <= set(task.remaining)
            own = {i for i, z in zip(ids, row.zones, strict=True) if z == k}
            assert own <= set(task.remaining)
            gone = {i for i, z in zip(ids, row.zones, strict=True) if z < k}
            assert not gone & set(task.remaining)


def _row(index, centres, stops_y, zones, reach):
    from planning.picking.stops import Stop

    fruits = [Fruit(f"f{k}", "apple", np.array(c, float), 0.04) for k, c in enumerate(centres)]
    stops = [Stop(np.array([0.0, y, 0.0])) for y in stops_y]
    return Row(index, Scene([], fruits), stops, np.array(zones), np.array(reach))


def _record(key, row, stop, y, A, P, fruits, status="done"):
    r = {"key": key, "row": row, "stop": stop, "status": status, "p_WB": [0.0, y, 0.0]}
    if status == "done":
        r.update(arm_time_s=A, views_wall_s=P / 2, planning_wall_s=P / 2, fruits=fruits)
    else:
        r.update(reason="RuntimeError: boom", attempts=2)
    return r


def test_figures_by_hand():
    spec = BlockSpec(rows=2, trees_per_row=1, platform_speed=0.5, row_spacing=4.0)
    rows = [
        _row(
            0,
            [[1, 0, 1], [1, 2, 1], [1, 3, 1], [1, 9, 1]],
            [0.0, 3.0],
            [0, 0, 1, 1],
            [True, True, True, False],
        ),
        _row(1, [[1, 3, 1]], [3.0], [0], [True]),
    ]
    seen = [
        {"fruit": "f0", "target": "a", "outcome": "picked", "reason": "", "arm_time_s": 4.0},
        {
            "fruit": "f1",
            "target": "b",
            "outcome": "unreachable",
            "reason": "no IK",
            "arm_time_s": 0.0,
        },
    ]
    again = [
        {"fruit": "f1", "target": "c", "outcome": "planned", "reason": "", "arm_time_s": 5.0},
        {"fruit": "f2", "target": "d", "outcome": "planned", "reason": "", "arm_time_s": 6.0},
    ]
    records = [
        _record("r0s0", 0, 0, 0.0, 10.0, 4.0, seen),
        _record("r0s1", 0, 1, 3.0, 20.0, 30.0, again),
        _record("r1s0", 1, 0, 3.0, 0.0, 0.0, [], status="failed"),
    ]
    records[0]["executed"] = True
    f = block_figures(spec, rows, records)
    out = {(x["row"], x["fruit"]): x["outcome"] for x in f["fruits_detail"]}
    # f1: the first stop's outcome counts; f3: reached by no stop; row 1: its stop failed
    assert out == {
        (0, "f0"): "picked",
        (0, "f1"): "unreachable",
        (0, "f2"): "planned",
        (0, "f3"): "out of reach",
        (1, "f0"): "stop failed",
    }
    assert (f["fruits"], f["reachable"], f["planned"], f["picked"]) == (5, 4, 2, 1)
    assert f["stops_failed"] == [{"stop": "r1s0", "reason": "RuntimeError: boom", "attempts": 2}]
    # drives: 0 -> 3 m along row 0 (6 s), then the turn to row 1 at x = 4 m, same y (8 s)
    assert f["platform_distance_m"] == pytest.approx(7.0)
    assert f["platform_time_s"] == pytest.approx(14.0)
    # T = (4 + 10) + (30 + 20) + 0 + 14 = 78 s; overlapped 10 + 30 + 0 + 14 = 54 s
    assert f["block_time_s"]["sequential"] == pytest.approx(78.0)
    assert f["block_time_s"]["overlapped"] == pytest.approx(54.0)
    assert f["throughput_fruit_per_h"]["sequential"] == pytest.approx(3600 * 2 / 78)
    assert f["throughput_fruit_per_h"]["overlapped"] == pytest.approx(3600 * 2 / 54)
    assert f["arm_time_per_fruit_s"] == pytest.approx(30.0 / 2)
    assert (f["executed_stops"], f["picked_at_executed_stops"]) == (1, 1)
    assert f["planned_twice"] == 1  # f1, planned again at r0s1
    assert f["by_row"]["1"] == {"fruits": 1, "reachable": 1, "planned": 0, "picked": 0, "stops": 1}


def test_folder_of_scene_files_is_one_row_each(tmp_path):
    import yaml

    from planning.orchard import generate_orchard
    from planning.scene import scene_to_dict

    scenes = [generate_orchard(s, fruits=5, base_height=1.1) for s in (7, 8)]
    for k, scene in enumerate(scenes):
        (tmp_path / f"row{k}.yaml").write_text(yaml.safe_dump(scene_to_dict(scene)))
    spec = load_block(tmp_path)
    assert spec.rows == 2 and len(spec.scenes) == 2
    rows = plan_rows(spec)
    for row, scene in zip(rows, scenes, strict=True):
        got = np.array([f.center for f in row.world.fruits])
        assert np.allclose(got, [f.center for f in scene.fruits])
        assert len(row.stops) >= 1
