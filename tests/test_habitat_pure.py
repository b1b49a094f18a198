"""The Habitat backend's pure parts (no habitat here): frames, config, datasets (paths,
the HM3D-v2 episode numbering), metrics against navprobe's own (fastdtw and exact nDTW,
the stop rule, unreachable starts), the move_to loop and goal choice with fakes, the
install check, and the folder's syntax and imports under Python 3.8."""

from __future__ import annotations

import ast
import gzip
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from navprobe import metrics as reference_metrics
from navprobe.core.camera import CameraConfig
from navprobe.core.camera import camera_to_world as np_camera_to_world
from navprobe.core.geometry import Pose, quat_to_yaw, yaw_to_quat
from navprobe_envkit.habitat import check_install, config, datasets, follower, frames, metrics
from py38 import PY38, compiles_under_py38

FOLDER = Path(__file__).resolve().parents[1] / "src" / "navprobe_envkit" / "habitat"
PURE = ("frames", "config", "datasets", "metrics", "follower", "check_install")


# -- frames --------------------------------------------------------------------------------
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.1, math.pi / 2])
def test_quaternion_yaw_round_trip_and_agree_with_navprobe(yaw):
    q = frames.yaw_to_quaternion(yaw)
    assert np.allclose(q, yaw_to_quat(yaw))
    assert math.isclose(frames.quaternion_to_yaw(q), quat_to_yaw(q), abs_tol=1e-12)
    assert math.isclose(math.cos(frames.quaternion_to_yaw(q) - yaw), 1.0, abs_tol=1e-12)


def test_quaternion_objects_with_attributes_read_like_sequences():
    class Quat:  # numpy-quaternion exposes x, y, z, w (its constructor order is w, x, y, z)
        x, y, z, w = 0.0, math.sin(0.3), 0.0, math.cos(0.3)

    pose = frames.agent_pose(np.array([1.0, 0.2, -3.0]), Quat())
    assert pose == {"position": [1.0, 0.2, -3.0], "yaw": pytest.approx(0.6)}


def test_positive_yaw_turns_left_from_minus_z():
    c2w = np.array(frames.camera_to_world([0, 0, 0], math.pi / 2, pitch_deg=0.0))
    forward = c2w[:3, :3] @ [0.0, 0.0, -1.0]
    assert np.allclose(forward, [-1.0, 0.0, 0.0])  # facing -z, left is -x


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_camera_to_world_matches_navprobe_camera(yaw):
    pose = Pose((1.0, 0.1, 2.0), yaw)
    ours = frames.camera_to_world(pose.position, yaw, height=1.2, pitch_deg=-30.0)
    assert np.allclose(ours, np_camera_to_world(pose, CameraConfig()))
    assert np.allclose(np.array(ours)[:3, 3], [1.0, 1.3, 2.0])
    down = np.array(ours)[:3, :3] @ [0.0, 0.0, -1.0]
    assert math.isclose(down[1], -0.5, abs_tol=1e-12)  # 30 degrees below the horizon


def test_intrinsics_match_navprobe_camera_and_refuse_bad_fov():
    assert np.allclose(frames.intrinsics(960, 540, 135), CameraConfig().intrinsics)
    with pytest.raises(ValueError, match="hfov"):
        frames.intrinsics(960, 540, 180)


def test_depth_from_normalised_and_metric_images():
    normalised = np.array([[[0.0], [0.5]], [[1.0], [0.25]]], dtype=np.float32)
    metres = frames.depth_metres(normalised, 0.1, 5.0, normalized=True)
    assert metres.shape == (2, 2) and metres.dtype == np.float32
    assert np.allclose(metres, [[0.1, 2.55], [5.0, 1.325]])
    raw = np.array([[0.0, 7.0], [2.0, 0.05]])
    assert np.allclose(
        frames.depth_metres(raw, 0.1, 5.0, normalized=False), [[0.1, 5.0], [2.0, 0.1]]
    )


# -- config --------------------------------------------------------------------------------
def test_paper_settings_for_vln_and_objectnav():
    vln = config.paper_settings(config.benchmark("r2r"), "val_unseen", data_root="/d")
    obj = config.paper_settings(config.benchmark("objectnav"), "val", data_root="/d")
    agent = "habitat.simulator.agents.main_agent"
    rgb = f"{agent}.sim_sensors.rgb_sensor"
    depth = f"{agent}.sim_sensors.depth_sensor"
    for s in (vln, obj):
        assert (s[f"{rgb}.width"], s[f"{rgb}.height"], s[f"{rgb}.hfov"]) == (960, 540, 135)
        assert s[f"{depth}.position"] == [0.0, 1.2, 0.0] == s[f"{rgb}.position"]
        assert s[f"{depth}.orientation"][0] == pytest.approx(math.radians(-30))
        assert (s[f"{depth}.min_depth"], s[f"{depth}.max_depth"]) == (0.1, 5.0)
        assert s[f"{depth}.normalize_depth"] is False
        assert s["habitat.simulator.forward_step_size"] == 0.25
        assert s["habitat.simulator.turn_angle"] == 30
        assert s["habitat.environment.max_episode_steps"] == 500
        assert s["habitat.simulator.habitat_sim_v0.allow_sliding"] is False
    success = "habitat.task.measurements.success.success_distance"
    assert (vln[success], vln[f"{agent}.radius"], vln["habitat.task.type"]) == (3.0, 0.10, "VLN-v0")
    assert (obj[success], obj[f"{agent}.radius"]) == (1.0, 0.18)
    assert vln[f"{agent}.height"] == 1.2  # the paper's VLN agent; sizes the navmesh
    assert obj[f"{agent}.height"] == 0.88
    assert vln["habitat.dataset.type"] == "R2RVLN-v1"
    assert obj["habitat.dataset.type"] == "ObjectNav-v1"
    assert vln["habitat.dataset.data_path"] == (
        "/d/data/datasets/R2R_VLNCE_v1-3_preprocessed/val_unseen/val_unseen.json.gz"
    )
    assert obj["habitat.simulator.scene_dataset"] == (
        "/d/data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json"
    )
    assert "habitat.simulator.scene_dataset" not in vln  # Matterport3D: "default"
    assert not any(".agent_0" in key for key in [*vln, *obj])


def test_paper_settings_resolve_a_relative_data_root(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = config.paper_settings(config.benchmark("objectnav"), "val", data_root="rel/../data_root")
    root = str(tmp_path / "data_root")
    assert s["habitat.dataset.scenes_dir"] == os.path.join(root, "data/scene_datasets")
    assert s["habitat.dataset.data_path"] == os.path.join(
        root, "data/datasets/objectnav/hm3d/v2/val/val.json.gz"
    )
    assert s["habitat.simulator.scene_dataset"].startswith(root + os.sep)
    for key in ("habitat.dataset.scenes_dir", "habitat.dataset.data_path"):
        dot = config.paper_settings(config.benchmark("r2r"), "val_seen", data_root=".")[key]
        assert os.path.isabs(dot) and dot.startswith(str(tmp_path) + os.sep)


def test_a_semantic_camera_is_added_like_the_rgb_one():
    plain = config.paper_settings(config.benchmark("r2r"), "val", data_root="/d")
    sem = config.paper_settings(config.benchmark("r2r"), "val", data_root="/d", semantic=True)
    key = f"{config.MAIN_AGENT}.sim_sensors.semantic_sensor"
    assert not any(k.startswith(key) for k in plain) and config.sensor_overrides(False) == []
    for field in ("width", "height", "hfov", "position", "orientation"):
        assert sem[f"{key}.{field}"] == sem[f"{config.MAIN_AGENT}.sim_sensors.rgb_sensor.{field}"]
    assert config.sensor_overrides(True) == [
        "+habitat/simulator/sim_sensors@habitat.simulator.agents.main_agent.sim_sensors."
        "semantic_sensor=semantic_sensor"
    ]


def test_hydra_overrides_quote_strings_and_bracket_lists():
    overrides = config.habitat_overrides({"a.b": "x/{y}.gz", "c": [0.0, 1.2], "d": False, "e": 3})
    assert overrides == ["a.b='x/{y}.gz'", "c=[0.0,1.2]", "d=False", "e=3"]


def test_habitat_lab_versions_and_agent_name():
    for version in ("0.2.5", "0.3.3"):
        config.check_habitat_lab(version)  # hydra configs, navmesh rebuilt: accepted
    with pytest.raises(ValueError, match=r"0\.2\.3"):
        config.check_habitat_lab("0.2.1")
    for version in ("0.2.3", "0.2.4"):
        with pytest.raises(ValueError, match=r"default_agent_navmesh came with 0\.2\.5"):
            config.check_habitat_lab(version)
    config.check_agent_names(["main_agent"], "0.2.3", "benchmark/nav/vln_r2r.yaml")
    with pytest.raises(ValueError, match=r"0\.2\.9: benchmark/nav/vln_r2r\.yaml has agents "
                       r"\['agent_0'\], not 'main_agent'"):  # fmt: skip
        config.check_agent_names(iter(["agent_0"]), "0.2.9", "benchmark/nav/vln_r2r.yaml")
    with pytest.raises(ValueError, match="r2r, rxr, objectnav"):
        config.benchmark("mp3d")


def test_registered_rxr_dataset_takes_the_config_keyword():
    """habitat.Env builds its dataset with make_dataset(id_dataset=..., config=...): the
    RxR class the backend registers must take `config` (read from backend.py's source,
    which needs habitat to import)."""
    tree = ast.parse((FOLDER / "backend.py").read_text())
    (cls,) = [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == "RxRDataset"]
    (init,) = [n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__init__"]
    assert [a.arg for a in init.args.args] == ["self", "config"]
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, "id", None) == "make_dataset"]  # fmt: skip
    assert calls and all({k.arg for k in c.keywords} == {"id_dataset", "config"} for c in calls)


# -- datasets ------------------------------------------------------------------------------
def _write(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(path, "wt") as f:
        json.dump(data, f)
    return path


def _r2r(root: Path, scene: str = "mp3d/s1/s1.glb") -> Path:
    split = root / "data/datasets/R2R_VLNCE_v1-3_preprocessed/val_unseen"
    episode = {"episode_id": 7, "scene_id": scene, "start_position": [0, 0, 0]}
    _write(split / "val_unseen_gt.json.gz", {"7": {"locations": [[0, 0, 0], [1, 0, 0]]}})
    return _write(split / "val_unseen.json.gz", {"episodes": [episode], "instruction_vocab": {}})


def test_vln_episodes_gt_and_scene_check(tmp_path):
    path = _r2r(tmp_path)
    episodes = datasets.load_episodes(str(path))
    assert datasets.episode_key(episodes[0]) == ("s1", "7")
    gt = datasets.gt_file(str(path))
    assert gt is not None and gt.endswith("val_unseen_gt.json.gz")
    assert datasets.load_gt_locations(gt) == {"7": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]}
    scenes = str(tmp_path / "data/scene_datasets")
    with pytest.raises(datasets.DataError) as err:
        datasets.check_scenes(episodes, scenes)
    message = str(err.value)
    assert "\n" not in message and "mp3d/s1/s1.glb" in message
    assert os.path.join(scenes, "mp3d/s1/s1.glb") in message
    (tmp_path / "data/scene_datasets/mp3d/s1").mkdir(parents=True)
    (tmp_path / "data/scene_datasets/mp3d/s1/s1.glb").write_bytes(b"")
    datasets.check_scenes(episodes, scenes)  # present now: no error


def test_objectnav_content_files_scene_dataset_config_and_select(tmp_path):
    split = tmp_path / "data/datasets/objectnav/hm3d/v2/val"
    _write(split / "val.json.gz", {"episodes": [], "category_to_task_category_id": {}})
    scene = "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    config_file = "./data/scene_datasets/hm3d/hm3d_annotated_basis.scene_dataset_config.json"
    episodes = [{"episode_id": "0", "scene_id": scene, "scene_dataset_config": config_file}]
    _write(split / "content/TEEsavR23oF.json.gz", {"episodes": episodes})
    loaded = datasets.load_episodes(str(split / "val.json.gz"))
    assert datasets.select(loaded, [("TEEsavR23oF", "0")]) == episodes
    with pytest.raises(datasets.DataError, match="'9' of scene 'TEEsavR23oF'"):
        datasets.select(loaded, [("TEEsavR23oF", "9")])
    missing = datasets.missing_scenes(loaded, str(tmp_path / "data/scene_datasets"), str(tmp_path))
    assert [Path(p).name for _, p in missing] == [
        "TEEsavR23oF.basis.glb", "hm3d_annotated_basis.scene_dataset_config.json"]  # fmt: skip
    assert datasets.scene_path("data/scene_datasets/mp3d/a/a.glb", "/s") == "/s/mp3d/a/a.glb"


def test_unreadable_episode_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "val.json.gz"
    bad.write_text("not gzip")
    with pytest.raises(datasets.DataError, match=r"val\.json\.gz: not a gzip JSON file"):
        datasets.load_episodes(str(bad))


def test_loaded_scene_ids_are_checked_as_built_for_any_data_root(tmp_path, monkeypatch):
    """habitat-lab's loaders join scenes_dir to each scene_id (data/scene_datasets/ prefix
    dropped); the server checks that built path as it is, from a relative data root too."""
    (tmp_path / "data/scene_datasets/hm3d_v0.2/val/00800-T").mkdir(parents=True)
    (tmp_path / "data/scene_datasets/hm3d_v0.2/val/00800-T/T.basis.glb").write_bytes(b"")
    monkeypatch.chdir(tmp_path / "data")
    settings = config.paper_settings(config.benchmark("objectnav"), "val", data_root="..")
    scenes_dir = settings["habitat.dataset.scenes_dir"]
    raw = "data/scene_datasets/hm3d_v0.2/val/00800-T/T.basis.glb"
    built = datasets.scene_path(raw, scenes_dir)  # as the loader builds it
    assert built == str(tmp_path / "data/scene_datasets/hm3d_v0.2/val/00800-T/T.basis.glb")
    config_file = datasets.absolute_config(
        "./data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json", ".."
    )
    assert config_file == str(
        tmp_path / "data/scene_datasets/hm3d_v0.2/hm3d_annotated_basis.scene_dataset_config.json"
    )
    assert datasets.absolute_config("default", "..") == "default"
    assert datasets.absolute_config("/abs/x.json", "..") == "/abs/x.json"
    assert datasets.built_scene_files(built, "default") == [built]
    datasets.check_files("T", datasets.built_scene_files(built))  # present: no error
    with pytest.raises(datasets.DataError, match=r"scene T not found: looked at .*hm3d_v0\.2/"
                       r"hm3d_annotated_basis\.scene_dataset_config\.json$"):  # fmt: skip
        datasets.check_files("T", datasets.built_scene_files(built, config_file))
    # joining a built (absolute) id to scenes_dir again must not be what is checked
    with pytest.raises(datasets.DataError, match=r"looked at /elsewhere/T\.glb"):
        datasets.check_files("T", ["/elsewhere/T.glb"])


def test_vln_server_refuses_to_start_without_its_gt_file(tmp_path):
    path = _r2r(tmp_path)
    assert datasets.require_gt_file(str(path)).endswith("val_unseen_gt.json.gz")
    gt_path = path.parent / "val_unseen_gt.json.gz"
    gt_path.unlink()
    with pytest.raises(datasets.DataError) as err:
        datasets.require_gt_file(str(path))
    assert f"nDTW needs the dense ground truth {gt_path}: not found" in str(err.value)
    with pytest.raises(ValueError, match="dense ground-truth path"):
        metrics.ndtw([[0, 0, 0], [1, 0, 0]], [], 3.0)  # never the sparse reference_path
    gt = {"7": [[0.0, 0.0, 0.0]]}
    datasets.check_gt_covers(["7"], gt, "g.json.gz")
    with pytest.raises(datasets.DataError, match=r"g\.json\.gz: no ground truth for episode "
                       r"'8' \(and 1 more\)"):  # fmt: skip
        datasets.check_gt_covers(["7", "8", "9"], gt, "g.json.gz")


# -- HM3D-v2 episode numbering -------------------------------------------------------------
# Three content files (scene names sorting digits < upper case < lower case), whose own
# episode ids are NOT their indices. Global numbering over the scenes sorted by name:
# 4ok3 -> 0..2, Bcd9 -> 3..4, aXy7 -> 5..8.
HM3D_SCENES = {"aXy7": 4, "4ok3": 3, "Bcd9": 2}
HM3D_NUMBERS = {"4ok3": "00877", "Bcd9": "00801", "aXy7": "00830"}


def _hm3d_scene_id(scene: str) -> str:
    return f"hm3d_v0.2/val/{HM3D_NUMBERS[scene]}-{scene}/{scene}.basis.glb"


def _hm3d_split(root: Path) -> Path:
    split = root / "data/datasets/objectnav/hm3d/v2/val"
    for scene, n in HM3D_SCENES.items():
        episodes = [{"episode_id": str(100 - 7 * i), "scene_id": _hm3d_scene_id(scene),
                     "object_category": "chair", "info": {"mark": f"{scene}#{i}"}}
                    for i in range(n)]  # fmt: skip
        _write(split / f"content/{scene}.json.gz", {"episodes": episodes})
    (split / "content/notes.txt").write_text("not a content file")
    return _write(split / "val.json.gz", {"episodes": [], "category_to_task_category_id": {}})


def test_content_files_load_in_habitat_labs_scene_order(tmp_path):
    split = _hm3d_split(tmp_path)
    assert [s for s, _ in datasets.content_files(str(split))] == ["4ok3", "Bcd9", "aXy7"]
    assert datasets.content_counts(str(split)) == [("4ok3", 3), ("Bcd9", 2), ("aXy7", 4)]
    raw = datasets.load_episodes(str(split))
    assert [e["info"]["mark"] for e in raw][:4] == ["4ok3#0", "4ok3#1", "4ok3#2", "Bcd9#0"]


def test_habitat_numbering_is_the_index_in_each_content_file(tmp_path):
    numbered = datasets.habitat_numbered(str(_hm3d_split(tmp_path)))
    assert len(numbered) == 9
    keys = [datasets.episode_key(e) for e in numbered]
    assert len(set(keys)) == 9
    assert keys[:5] == [("4ok3", "0"), ("4ok3", "1"), ("4ok3", "2"), ("Bcd9", "0"), ("Bcd9", "1")]
    assert numbered[1]["file_episode_id"] == "93"  # the file's own id, kept aside
    assert all(e["info"]["mark"] == f"{k[0]}#{k[1]}" for e, k in zip(numbered, keys, strict=True))


def test_published_global_ids_translate_to_scene_and_index_in_file(tmp_path):
    split = _hm3d_split(tmp_path)
    entries = [{"id": "4", "scene_id": _hm3d_scene_id("Bcd9")},
               {"id": 0, "scene_id": _hm3d_scene_id("4ok3")},
               {"id": "8", "scene_id": _hm3d_scene_id("aXy7")},
               {"id": "5", "scene_id": _hm3d_scene_id("aXy7")}]  # fmt: skip
    pairs = datasets.published_to_local(entries, datasets.content_counts(str(split)))
    assert pairs == [(_hm3d_scene_id("Bcd9"), "1"), (_hm3d_scene_id("4ok3"), "0"),
                     (_hm3d_scene_id("aXy7"), "3"), (_hm3d_scene_id("aXy7"), "0")]  # fmt: skip
    wanted = [(datasets.scene_name(s), i) for s, i in pairs]
    chosen = datasets.select(datasets.habitat_numbered(str(split)), wanted)
    assert [e["info"]["mark"] for e in chosen] == ["Bcd9#1", "4ok3#0", "aXy7#3", "aXy7#0"]
    listed = tmp_path / "hm3dv2_100.json"
    listed.write_text(json.dumps(entries))
    assert datasets.translate_published_list(str(listed), str(split)) == pairs


def test_published_ids_that_do_not_fit_the_content_files_are_refused(tmp_path):
    counts = datasets.content_counts(str(_hm3d_split(tmp_path)))
    with pytest.raises(datasets.DataError, match=r"entry 0: episode 3 is in scene Bcd9 here"):
        datasets.published_to_local([{"id": 3, "scene_id": _hm3d_scene_id("4ok3")}], counts)
    with pytest.raises(datasets.DataError, match="entry 1: episode 9 is beyond the 9 episodes"):
        datasets.published_to_local(
            [
                {"id": 0, "scene_id": _hm3d_scene_id("4ok3")},
                {"id": 9, "scene_id": _hm3d_scene_id("aXy7")},
            ],
            counts,
        )
    with pytest.raises(datasets.DataError, match="entry 0: expected"):
        datasets.published_to_local([{"id": "x", "scene_id": "s"}], counts)


@pytest.mark.parametrize(("name", "key"), [
    ("00800-TEEsavR23oF", "TEEsavR23oF"), ("TEEsavR23oF.json.gz", "TEEsavR23oF"),
    ("hm3d_v0.2/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", "TEEsavR23oF"),
    ("abc-def.json.gz", "abc-def")])  # fmt: skip
def test_published_scene_key(name, key):
    assert datasets.published_scene_key(name) == key


# -- metrics against navprobe.metrics -----------------------------------------------------
def _euclid(point, goals):  # a plain geodesic: the open floor
    return min(math.dist(point, g) for g in goals)


TRAJECTORIES = [
    # stops 1 m from the goal after a detour with a repeated position (a blocked step)
    ([[0, 0, 0], [0, 0, -1], [0, 0, -1], [1, 0, -2], [2, 0, -3], [3, 0, -3]], True),
    # ends within 3 m but never calls STOP
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], False),
    # walks away: no success, OSR from the start only
    ([[0, 0, 0], [-1, 0, 0], [-2, 0, 1], [-4, 0, 1]], True),
]


@pytest.mark.parametrize(("path", "stop"), TRAJECTORIES)
@pytest.mark.parametrize("exact", [False, True])
def test_vln_metrics_match_navprobe(path, stop, exact):
    goal = [4.0, 0.0, -3.0]
    reference = [[0, 0, 0], [1, 0, -1], [2, 0, -2], [3, 0, -3], [4, 0, -3]]
    ours = metrics.vln_metrics(path, reference, goal, _euclid, stop, exact_dtw=exact)
    dists = [_euclid(p, [goal]) for p in path]
    theirs = reference_metrics.vln_episode_metrics(path, reference, dists, stop)  # fastdtw
    theirs["ndtw"] = reference_metrics.ndtw(path, reference, 3.0, exact=exact)
    theirs["sdtw"] = theirs["success"] * theirs["ndtw"]
    assert ours == pytest.approx(theirs)


def test_ndtw_defaults_to_fastdtw_like_navprobe_and_vln_ce():
    """On random walks where fastdtw's approximation costs more than exact DTW, the
    default nDTW is fastdtw's (as navprobe.metrics and VLN-CE compute it)."""
    rng = np.random.default_rng(0)
    path, reference = (rng.normal(size=(69, 3)) * 3).tolist(), (rng.normal(size=(40, 3)) * 3)
    reference = reference.tolist()
    fast, exact = metrics.ndtw(path, reference, 3.0), metrics.ndtw(path, reference, 3.0, True)
    assert fast == pytest.approx(reference_metrics.ndtw(path, reference, 3.0))
    assert exact == pytest.approx(reference_metrics.ndtw(path, reference, 3.0, exact=True))
    assert fast < exact * 0.95  # the two really differ here
    assert metrics.fast_dtw(path, reference) == pytest.approx(
        reference_metrics.dtw_distance(path, reference)
    )


def test_missing_fastdtw_is_named_and_exact_dtw_still_works(monkeypatch):
    monkeypatch.setitem(sys.modules, "fastdtw", None)  # import fastdtw now fails
    with pytest.raises(metrics.MissingDependency, match=r"pip install fastdtw \(or serve "
                       r"with --exact-dtw\)"):  # fmt: skip
        metrics.require_fastdtw()
    path, reference = [[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [1, 0, 1]]
    with pytest.raises(ImportError, match="nDTW uses fastdtw"):
        metrics.vln_metrics(path, reference, [1, 0, 1], _euclid, True)
    exact = metrics.vln_metrics(path, reference, [1, 0, 1], _euclid, True, exact_dtw=True)
    assert exact["ndtw"] == pytest.approx(math.exp(-1.0 / 6.0))


def test_exact_dtw_equals_navprobe_exact_dtw_on_unequal_lengths():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(9, 3)), rng.normal(size=(5, 3))
    assert metrics.dtw(a.tolist(), b.tolist()) == pytest.approx(
        reference_metrics.dtw_distance(a, b, exact=True)
    )


@pytest.mark.parametrize(("path", "stop"), TRAJECTORIES)
def test_objectnav_metrics_match_navprobe(path, stop):
    views = [[3.5, 0.0, -3.0], [-4.5, 0.0, 1.0]]
    ours = metrics.objectnav_metrics(path, views, _euclid, stop)
    dists = [_euclid(p, views) for p in path]
    assert ours == pytest.approx(reference_metrics.objectnav_episode_metrics(path, dists, stop))


def test_an_unreachable_start_scores_zero_instead_of_losing_the_episode():
    path, nowhere = [[0, 0, 0], [1, 0, 0]], (lambda p, g: math.inf)
    obj = metrics.objectnav_metrics(path, [[1, 0, 0]], nowhere, True)
    assert obj == {"success": 0.0, "spl": 0.0, "dtg": math.inf}
    vln = metrics.vln_metrics(path, [[0, 0, 0], [1, 0, 0]], [1, 0, 0], nowhere, True)
    assert (vln["ne"], vln["osr"], vln["success"], vln["spl"], vln["sdtw"]) == (
        math.inf, 0.0, 0.0, 0.0, 0.0)  # fmt: skip
    assert vln["path_length"] == 1.0 and 0.0 < vln["ndtw"] <= 1.0


@pytest.mark.parametrize(("used", "budget", "over", "counts"), [
    (0, 500, False, True), (499, 500, False, True),  # the STOP is the last allowed action
    (500, 500, False, False), (620, 500, False, False),  # budget spent: a late STOP
    (10, 500, True, False),  # habitat's own episode is over
])  # fmt: skip
def test_stop_counts_only_while_the_budget_lasts(used, budget, over, counts):
    assert metrics.stop_counts(used, budget, over) is counts


def test_a_late_stop_at_the_goal_scores_no_success():
    path, goal = [[0, 0, 0], [1, 0, 0], [2, 0, 0]], [2.5, 0.0, 0.0]
    late = metrics.stop_counts(actions_used=2, budget=2)
    m = metrics.vln_metrics(path, path, goal, _euclid, late)
    assert m["ne"] < 3.0 and m["osr"] == 1.0
    assert (m["success"], m["spl"], m["sdtw"]) == (0.0, 0.0, 0.0)
    on_time = metrics.vln_metrics(path, path, goal, _euclid, metrics.stop_counts(1, 2))
    assert on_time["success"] == 1.0 and on_time["spl"] == pytest.approx(2.5 / 2.5)


# -- follower ------------------------------------------------------------------------------
class FakeWorld:
    """An agent on a line, x metres from the origin; the follower walks it towards x = goal
    0.25 m a step (after one turn), answering STOP within `radius`."""

    def __init__(self, budget: int = 500, radius: float = 0.3):
        self.x, self.turned, self.budget, self.radius, self.log = 0.0, False, budget, radius, []

    def next_action(self, goal):
        if abs(goal[0] - self.x) < self.radius:
            return follower.STOP
        return follower.MOVE_FORWARD if self.turned else follower.TURN_LEFT

    def step(self, action):
        if len(self.log) >= self.budget:
            return False
        self.log.append(action)
        self.turned = self.turned or action == follower.TURN_LEFT
        self.x += 0.25 if action == follower.MOVE_FORWARD else 0.0
        return True

    def distance(self, goal):
        return abs(goal[0] - self.x)


def _follow(world: FakeWorld, goal_x: float, max_actions: int):
    return follower.follow([goal_x, 0, 0], world.next_action, world.step, world.distance,
                           max_actions)  # fmt: skip


def test_follow_stops_within_the_radius_without_executing_stop():
    world = FakeWorld()
    result = _follow(world, 2.0, 100)
    assert result == follower.FollowResult(actions=8, reached=True, truncated=False)
    assert follower.STOP not in world.log and world.log[0] == follower.TURN_LEFT
    assert abs(2.0 - world.x) < 0.3


def test_follow_caps_actions_and_reports_the_spent_budget():
    assert _follow(FakeWorld(), 10.0, 5) == follower.FollowResult(5, False, False)
    world = FakeWorld(budget=3)
    assert _follow(world, 10.0, 100) == follower.FollowResult(3, False, True)
    assert len(world.log) == 3


def test_snap_to_island_uses_the_agents_island_and_rejects_nan():
    calls = []

    def snap(point, island):
        calls.append(island)
        return [point[0], 0.0, point[2]] if island == 4 else [math.nan] * 3

    assert follower.snap_to_island([1, 2, 3], [0, 0, 0], snap, lambda p: 4) == [1.0, 0.0, 3.0]
    assert follower.snap_to_island([1, 2, 3], [0, 0, 0], snap, lambda p: 5) is None
    assert calls == [4, 5]


class FakeNavmesh:
    """Two islands: x < 10 is island 0, beyond is island 1; the floor is y = 0 and points
    more than `y_delta` above it are not navigable; (5, 0, 5) is inside a wall."""

    def __init__(self):
        self.calls = []

    def is_navigable(self, point, max_y_delta):
        self.calls.append(("is_navigable", max_y_delta))
        return abs(point[1]) <= max_y_delta and list(point) != [5.0, 0.0, 5.0]

    def island(self, point):
        return 0 if point[0] < 10 else 1

    def snap(self, point, island):
        self.calls.append(("snap", island))
        x = min(point[0], 9.5) if island == 0 else max(point[0], 10.5)
        return [x, 0.0, point[2]]


@pytest.mark.parametrize(("goal", "chosen", "snapped"), [
    ([2.0, 0.3, 1.0], [2.0, 0.3, 1.0], False),  # navigable within 0.5 m height: kept
    ([2.0, 0.8, 1.0], [2.0, 0.0, 1.0], True),  # 0.8 m above the floor: snapped
    ([5.0, 0.0, 5.0], [5.0, 0.0, 5.0], True),  # not navigable: snapped (here in place)
    ([12.0, 0.0, 1.0], [9.5, 0.0, 1.0], True),  # navigable, but another island
])  # fmt: skip
def test_goals_are_snapped_only_when_not_navigable_from_the_agent(goal, chosen, snapped):
    mesh = FakeNavmesh()
    got = follower.choose_goal(goal, [0, 0, 0], mesh.is_navigable, mesh.snap, mesh.island)
    assert got == chosen
    assert ("snap", 0) in mesh.calls if snapped else ("snap", 0) not in mesh.calls
    assert ("is_navigable", 0.5) in mesh.calls


def test_a_goal_is_never_snapped_onto_another_floor():
    # Two floors (y 0 and 3); for z > 4 the floor-0 navmesh is blocked (a wall below a
    # floor-1 room), and a point there snaps to floor 1 when it is nearer to it.
    def snap(point, island):
        if point[2] > 4:
            return [point[0], 3.0, point[2]] if point[1] > 1.5 else [point[0], 0.0, 3.9]
        return [point[0], 0.0 if point[1] < 1.5 else 3.0, point[2]]

    def not_navigable(point, max_y_delta):
        return False

    def one_island(point):
        return 0

    def choose(goal, agent):
        return follower.choose_goal(goal, agent, not_navigable, snap, one_island)

    assert choose([2.0, 0.2, 1.0], [0, 0, 0]) == [2.0, 0.0, 1.0]  # snapped on this floor
    # 1.8 m up above the blocked spot: the nearest point is upstairs; the goal's (x, z) at
    # the agent's height is taken instead, on the agent's floor.
    assert choose([2.0, 1.8, 5.0], [0, 0, 0]) == [2.0, 0.0, 3.9]
    assert choose([2.0, 2.8, 5.0], [0, 3.0, 0]) == [2.0, 3.0, 5.0]  # upstairs: its floor
    # Nothing on the agent's floor near the goal: stay rather than change floors.
    assert choose([2.0, 1.8, 1.0], [0, 7.0, 0]) is None


def test_arrival_is_judged_by_planar_distance():
    assert follower.planar_distance([0, 0, 0], [0.3, 5.0, 0.4]) == pytest.approx(0.5)


# -- check_install -------------------------------------------------------------------------
def test_check_install_reports_missing_habitat_with_the_install_command(tmp_path):
    checks = check_install.run_checks(str(tmp_path), benchmarks=["r2r"])
    text = check_install.report(checks)
    by_name = {c.name: c for c in checks}
    assert by_name["python"].ok
    assert not by_name["habitat_sim"].ok and not by_name["habitat"].ok
    assert "MISSING habitat_sim" in text and "conda install habitat-sim=0.3.3" in text
    assert "pip install -e habitat-lab/habitat-lab" in by_name["habitat"].detail
    episodes = by_name["r2r val_unseen episodes"]
    assert not episodes.ok and "R2R_VLNCE_v1-3_preprocessed/val_unseen" in episodes.detail
    assert text.splitlines()[-1].endswith("missing")


def test_check_install_finds_episodes_gt_and_names_a_missing_scene(tmp_path):
    _r2r(tmp_path)
    fake_modules = {"habitat_sim": "0.3.3", "habitat": "0.3.3", "numpy": "1", "msgpack": "1"}

    def importer(name):
        return type("Module", (), {"__version__": fake_modules[name]})

    checks = {
        c.name: c for c in check_install.run_checks(str(tmp_path), ["r2r"], importer=importer)
    }
    assert not checks["fastdtw"].ok and "pip install fastdtw" in checks["fastdtw"].detail
    assert checks["habitat versions"].ok
    assert checks["r2r val_unseen episodes"].ok and checks["r2r val_unseen ground truth"].ok
    scenes = checks["r2r val_unseen scenes"]
    assert not scenes.ok and "mp3d/s1/s1.glb" in scenes.detail and "Matterport3D" in scenes.detail
    fake_modules["fastdtw"] = "0.3.4"
    names = [c.name for c in check_install.run_checks(str(tmp_path), ["r2r"], importer=importer)]
    assert "fastdtw" in names
    exact = check_install.run_checks(str(tmp_path), ["r2r"], importer=importer, exact_dtw=True)
    assert "fastdtw" not in [c.name for c in exact]
    (tmp_path / "data/datasets/R2R_VLNCE_v1-3_preprocessed/val_unseen/val_unseen_gt.json.gz"
     ).unlink()  # fmt: skip
    no_gt = {c.name: c for c in check_install.run_checks(str(tmp_path), ["r2r"], importer=importer)}
    assert not no_gt["r2r val_unseen ground truth"].ok
    assert "nDTW needs it" in no_gt["r2r val_unseen ground truth"].detail


# -- Python 3.8 ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(p.name for p in FOLDER.glob("*.py")))
def test_every_file_parses_as_python_3_8(name, tmp_path):
    compiles_under_py38(FOLDER / name, tmp_path)


def test_pure_modules_import_and_run_under_python_3_8():
    if not PY38.exists():
        pytest.skip(f"no Python 3.8 at {PY38}")
    code = (
        "import sys; sys.path.insert(0, 'src')\n"
        + "".join(f"import navprobe_envkit.habitat.{m}\n" for m in PURE)
        + "from navprobe_envkit.habitat import datasets, metrics, frames\n"
        "print(metrics.dtw([[0, 0, 0], [1, 0, 0]], [[0, 0, 0]]))\n"
        "print(frames.quaternion_to_yaw(frames.yaw_to_quaternion(0.5)))\n"
        "print(metrics.ndtw([[0, 0, 0], [3, 0, 0]], [[0, 0, 0], [3, 0, 0]], 3.0, exact=True))\n"
        "print(datasets.published_to_local([{'id': 4, 'scene_id': 'v/00001-B/B.basis.glb'}],"
        " [('A', 3), ('B', 2)]))\n"
        "print(metrics.stop_counts(500, 500))\n"
        "print('numpy' in sys.modules, 'fastdtw' in sys.modules)\n"
    )
    root = FOLDER.parents[2]
    out = subprocess.run(
        [str(PY38), "-c", code], cwd=root, check=True, capture_output=True, text=True
    )
    pair = "[('v/00001-B/B.basis.glb', '1')]"
    assert out.stdout.splitlines() == ["1.0", "0.5", "1.0", pair, "False", "False False"]


def test_main_check_install_exits_non_zero_and_serving_needs_a_token(tmp_path, capsys, monkeypatch):
    from navprobe_envkit.habitat.__main__ import main

    assert main(["--config", "objectnav", "--data-root", str(tmp_path), "--check-install"]) == 1
    out = capsys.readouterr().out
    assert "MISSING habitat_sim" in out and "objectnav val episodes" in out
    monkeypatch.delenv("NAVPROBE_ENV_TOKEN", raising=False)
    assert main(["--config", "r2r"]) == 2
    assert "NAVPROBE_ENV_TOKEN" in capsys.readouterr().err
