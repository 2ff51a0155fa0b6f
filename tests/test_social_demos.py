"""Social demonstrations in one format: from real ETH/UCY walkers, from SCAND bags (Jackal and Spot topics,
written here with SCAND's topic names and message types, as SCAND's own bags are not reachable from this
machine) and from teleoperated simulator runs; the file round trip and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from alignav.models.errors import BagError, DatasetError
from alignav.models.social import beam_angles, scan_from_points, unpack_bev
from alignav.sim.scand_bag import ScandBagWriter
from alignav.store.social_demos import from_bag, load_demos, save_demos

from .conftest import run_cli, shared_data


def _person_cloud(rel_xy: np.ndarray, z0: float = -0.45) -> np.ndarray:
    """A person 0.25 m round standing at ``rel_xy`` (sensor frame) and the ground below the sensor."""
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    rings = [np.column_stack([rel_xy[0] + 0.25 * np.cos(a), rel_xy[1] + 0.25 * np.sin(a), np.full_like(a, z)])
             for z in (-0.2, 0.3, 0.8)]
    g = np.mgrid[-3:3:0.5, -3:3:0.5].reshape(2, -1).T
    ground = np.column_stack([g, np.full(len(g), z0)])
    return np.vstack(rings + [ground])


def _write_drive(path, robot: str, nan_at: int | None = None, length_m: float = 15.0, extra: bool = False) -> None:
    """A 1 m/s straight drive along +x past a person standing at (8, 1), as SCAND's robots record it."""
    with ScandBagWriter(path, robot=robot, extra=extra) as w:
        for k in range(int(length_m * 10)):
            t_ns = 1_000_000_000 + k * 100_000_000
            x = 0.1 * k
            w.odometry(t_ns, float("nan") if k == nan_at else x, 0.0, 0.0, 1.0, 0.0)
            if k % 2 == 0:
                w.cloud(t_ns, _person_cloud(np.array([8.0 - x, 1.0])))
            w.joy(t_ns, [0.0, 1.0, 0.0, 0.0], [0, 0, 0, 0])
            if extra and k % 50 == 0:
                w.tag(t_ns, "frontal_approach")


@pytest.mark.parametrize("robot", ["jackal", "spot"])
def test_a_scand_bag_becomes_demonstrations(tmp_path, robot):
    bag = tmp_path / f"{robot}.bag"
    _write_drive(bag, robot, nan_at=37)
    demos, info = from_bag(bag)
    assert info["odometry_topic"] == ("/jackal_velocity_controller/odom" if robot == "jackal" else "/odom")
    assert info["odometry_dropped_nan"] == 1 and info["joystick_messages"] == 150
    # Every 0.5 s from 1 s on while a pose more than 10 m ahead remains (the last at x 14.9 m): t = 1.0 .. 5.5 s.
    assert len(demos) == info["states"] == 10
    np.testing.assert_allclose(demos.velocity, np.tile([1.0, 0.0], (10, 1)), atol=1e-9)
    assert np.all(demos.goal[:, 0] > 10.0) and np.all(np.abs(demos.goal[:, 1]) < 1e-9)
    np.testing.assert_allclose(demos.future[0, :5, 0], 0.4 * np.arange(1, 6), atol=1e-9)  # 0.4 s apart at 1 m/s
    # The person, 8 m ahead and 1 m left at the first state, in the scan where a laser would see them.
    beam = int(np.argmin(np.abs(beam_angles() - np.arctan2(1.0, 8.0))))
    assert demos.scan[0, beam] == pytest.approx(np.hypot(8.0, 1.0) - 0.25, abs=0.1)
    assert np.isinf(demos.scan[0, 0])  # behind: nothing (the ground is not an obstacle)
    # The bird's-eye raster keeps the cloud's points round the person (ego frame: row y, column x, 0.05 m).
    raster = unpack_bev(demos.bev[0])
    rows, cols = np.nonzero(raster)
    xy = np.column_stack([(cols + 0.5) * 0.05 - 10.0, (rows + 0.5) * 0.05 - 10.0])
    assert len(xy) > 20 and np.all(np.abs(np.linalg.norm(xy - [8.0, 1.0], axis=1) - 0.25) < 0.1)


def test_the_cli_imports_a_teleoperated_run_with_its_tags_and_round_trips(tmp_path):
    bag = tmp_path / "teleop.bag"
    _write_drive(bag, "spot", extra=True)
    out = tmp_path / "demos.npz"
    r = run_cli("social", "import", str(bag), "--out", str(out), "--tag", "sidewalk")
    assert r.returncode == 0, r.stderr
    assert "10 states" in r.stdout and "tags: frontal_approach" in r.stdout
    demos, meta = load_demos(out)
    assert len(demos) == 10 and meta["tags"] == ["frontal_approach", "sidewalk"]
    again = tmp_path / "again.npz"
    save_demos(again, demos, meta["tags"])
    d2, _ = load_demos(again)
    np.testing.assert_array_equal(d2.scan, demos.scan)
    np.testing.assert_array_equal(d2.path, demos.path)
    np.testing.assert_array_equal(d2.bev, demos.bev)
    assert unpack_bev(demos.bev).shape == (10, 400, 400) and unpack_bev(demos.bev).any()  # the scan's hits, rastered


def test_bad_bags_and_files_are_refused_with_what_is_missing(tmp_path):
    short = tmp_path / "short.bag"
    _write_drive(short, "jackal", length_m=6.0)
    with pytest.raises(DatasetError, match="no state has a pose more than 10 m ahead"):
        from_bag(short)
    data = short.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError):
        from_bag(cut)
    silent = tmp_path / "silent.bag"  # the topics declared, only the joystick written
    with ScandBagWriter(silent, robot="spot", extra=False) as w:
        w.joy(1_000_000_000, [0.0], [0])
    with pytest.raises(DatasetError, match="no odometry topic"):
        from_bag(silent)
    nan_only = tmp_path / "nan.bag"
    with ScandBagWriter(nan_only, robot="jackal", extra=False) as w:
        w.odometry(1_000_000_000, float("nan"), 0.0, 0.0, 0.0, 0.0)
        w.cloud(1_000_000_000, np.zeros((1, 3)))
    with pytest.raises(DatasetError, match=r"fewer than 2 usable odometry messages.*\(1 with NaN dropped\)"):
        from_bag(nan_only)
    not_npz = tmp_path / "x.npz"
    not_npz.write_bytes(b"nope")
    with pytest.raises(DatasetError, match="not a readable"):
        load_demos(not_npz)
    r = run_cli("social", "import", str(cut), "--out", str(tmp_path / "o.npz"))
    assert r.returncode != 0 and "cut.bag" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o.npz").exists()


def test_real_walkers_become_demonstrations_through_the_cli(tmp_path):
    out = tmp_path / "eth.npz"
    r = run_cli("social", "demos", "--data", str(shared_data("pedestrians")), "--out", str(out), "--stride", "10")
    assert r.returncode == 0, r.stderr
    demos, meta = load_demos(out)
    assert set(demos.scene) == {"biwi_eth", "biwi_hotel", "crowds_zara01", "crowds_zara02", "students001", "uni_examples"}
    assert len(demos) > 1000 and demos.people_start[-1] == len(demos.people) > 0
    assert np.all(np.linalg.norm(demos.goal, axis=1) >= 8.0)


def test_a_cloud_is_flattened_to_a_scan_without_the_ground():
    scan = scan_from_points(np.array([[2.0, 0.0, 0.2], [3.0, 0.0, -0.45], [5.0, 0.0, 2.5], [np.nan, 0, 0]]), (-0.3, 1.5))
    assert scan[180] == pytest.approx(2.0) and np.isinf(scan).sum() == 359


def test_bench_social_offline_reports_alpha_per_split_and_scene(tmp_path):
    """The benchmark's offline part on two small scenes in the ETH/UCY layout (the real figures are the benchmark's)."""
    import json
    data = tmp_path / "scenes"
    data.mkdir()
    for name, dy in (("crowds_zara01", 0.0), ("uni_examples", 0.3)):
        rows = []
        for f in range(0, 400, 10):  # four people crossing a plaza for 16 s
            rows.append(f"{f}\t1.0\t{1.0 + 0.05 * f}\t{5.0 + dy}")
            rows.append(f"{f}\t2.0\t{8.0}\t{0.5 + 0.03 * f}")
            if f < 240:  # two more, briefly: one of the four is held back to validate on
                rows.append(f"{f}\t4.0\t{20.0 - 0.05 * f}\t{5.5 + dy}")
                rows.append(f"{f}\t5.0\t{9.0}\t{12.0 - 0.03 * f}")
        for f in range(2000, 2400, 10):  # one who comes in the scene's last fifth: the held-out tracks
            rows.append(f"{f}\t3.0\t{0.5 + 0.05 * (f - 2000)}\t{3.0}")
        (data / f"{name}.txt").write_text("\n".join(rows) + "\n")
    out = tmp_path / "social.json"
    r = run_cli("bench", "social", "--parts", "offline", "--data", str(data), "--out", str(out), "--stride", "3",
                "--cache", str(tmp_path / "cache"), "--learn-epochs", "2")
    assert r.returncode == 0, r.stderr
    result = json.loads(out.read_text())
    for split in ("in_distribution", "out_of_distribution"):
        for method in ("classical", "classical_social", "bc", "bc_dn", "hybrid", "medirl"):
            s = result["offline"][split][method]
            assert set(s["alpha"]) == {"0.5", "1.0", "2.0", "3.0"} and s["median_hausdorff_m"] >= 0.0
    assert result["offline"]["out_of_distribution"]["classical"]["scenes"] == ["uni_examples"]
    assert result["per_scene"]["crowds_zara01"]["classical"]["n"] > 0
    # The learned ones are scored on held-out states only: the training scene's late track, the other scene whole.
    assert result["per_scene"]["crowds_zara01"]["bc"]["n"] < result["per_scene"]["crowds_zara01"]["classical"]["n"]
    assert result["per_scene"]["uni_examples"]["hybrid"]["n"] == result["per_scene"]["uni_examples"]["classical"]["n"]
    gate = result["learned"]["gate"]["out_of_distribution"]
    assert 0.0 <= gate["accuracy"] <= 1.0 and gate["classical_share"] + gate["learned_share"] == 1.0
    assert {"bc", "bc_dn", "gate", "medirl"} <= set(result["learned"]["training"])
    # One of the training scene's four early people is held back: the epochs kept and the gate's threshold are
    # chosen on them.
    gate_training = result["learned"]["training"]["gate"]
    assert gate_training["validation_states"] > 0 and 0.0 <= gate_training["threshold"] <= 1.0 + 1e-9
    assert 1 <= gate_training["kept_epoch"] <= 2 and len(gate_training["validation_loss"]) == 2
    assert "validation states" in out.with_suffix(".md").read_text()
    assert (tmp_path / "social_alpha.png").stat().st_size > 10_000 and out.with_suffix(".md").exists()


def test_walkers_who_never_reach_a_goal_ahead_give_no_state_in_the_arrays_shapes():
    from alignav.models.social import SCAN_BEAMS, concatenate_demos, demonstrations_from_tracks
    t = np.arange(10) * 0.4
    short = demonstrations_from_tracks("plaza", [(1, t, np.column_stack([0.1 * t, np.zeros(10)]))], 0.4)
    assert len(short) == 0 and short.scan.shape == (0, SCAN_BEAMS) and short.path_start.tolist() == [0]
    assert len(concatenate_demos([short, short])) == 0
