"""`serve-env habitat --check-install`: what the Habitat server needs, each line OK or
MISSING with what to install or where to put the file (stdlib only, runs anywhere)."""

from __future__ import annotations

import ctypes.util
import glob
import importlib
import os
import sys
from dataclasses import dataclass
from typing import Callable, Sequence

from navprobe_envkit.habitat import datasets
from navprobe_envkit.habitat.config import BENCHMARKS, Benchmark

HABITAT_SIM = "conda install habitat-sim=0.3.3 withbullet headless -c conda-forge -c aihabitat"
HABITAT_LAB = ("git clone --branch v0.3.3 of facebookresearch/habitat-lab, then "
               "pip install -e habitat-lab/habitat-lab")  # fmt: skip
DATA_HELP = {
    "r2r": "VLN-CE R2R_VLNCE_v1-3_preprocessed episodes (see docs/habitat.md)",
    "rxr": "VLN-CE RxR_VLNCE_v0 episodes (see docs/habitat.md)",
    "objectnav": "habitat-lab's HM3D v2 ObjectNav episodes objectnav_hm3d_v2 (see docs/habitat.md)",
}
SCENE_HELP = {
    "vln": "Matterport3D scenes for habitat (access form: see docs/habitat.md)",
    "objectnav": "HM3D v0.2 val scenes and their scene dataset config in a hm3d_v0.2 "
    "folder (see docs/habitat.md)",
}
FASTDTW = "pip install fastdtw (or serve with --exact-dtw)"


@dataclass(frozen=True)
class Check:
    """One requirement: its name, whether it is met, what was found or what to do."""

    name: str
    ok: bool
    detail: str

    def line(self) -> str:
        return f"{'OK' if self.ok else 'MISSING':8s}{self.name}: {self.detail}"


def check_python() -> Check:
    version = ".".join(map(str, sys.version_info[:3]))
    ok = sys.version_info >= (3, 8)
    return Check("python", ok, version if ok else f"{version}; the server needs Python >= 3.8")


def check_module(name: str, install: str, importer: Callable = importlib.import_module) -> Check:
    """Whether `name` imports, with its version, or the command that installs it."""
    try:
        module = importer(name)
    except Exception as exc:  # a broken install raises more than ImportError
        return Check(name, False, f"{type(exc).__name__}: {exc}; install: {install}")
    return Check(name, True, f"version {getattr(module, '__version__', 'unknown')}")


def check_versions_match(sim: Check, lab: Check) -> Check | None:
    """habitat-sim and habitat-lab must share their minor version; None if either is absent."""
    if not (sim.ok and lab.ok):
        return None
    minor = [c.detail.split()[-1].split(".")[:2] for c in (sim, lab)]
    ok = minor[0] == minor[1]
    detail = "same minor version" if ok else f"{sim.detail} vs {lab.detail}; install matching ones"
    return Check("habitat versions", ok, detail)


def check_gpu(dev: str = "/dev", gpu_device_id: int = 0) -> Check:
    """A GPU device node and an EGL library (habitat-sim headless renders through EGL);
    with `gpu_device_id` -1 (rendering on the CPU), Mesa's EGL and its software driver."""
    if gpu_device_id < 0:
        return check_cpu_egl()
    devices = glob.glob(os.path.join(dev, "nvidia[0-9]*")) + glob.glob(
        os.path.join(dev, "dri", "renderD*")
    )
    egl = ctypes.util.find_library("EGL")
    if devices and egl:
        return Check("EGL/GPU", True, f"{devices[0]}, {egl}")
    lacking = [] if devices else ["no GPU device under " + dev]
    lacking += [] if egl else ["no libEGL"]
    return Check("EGL/GPU", False, "; ".join(lacking) + "; install the GPU driver with its EGL "
                 "library (NVIDIA: the driver's libnvidia-gl package)")  # fmt: skip


MESA_DRIVERS = ("/usr/lib/x86_64-linux-gnu/dri", "/usr/lib/aarch64-linux-gnu/dri", "/usr/lib/dri",
                "/usr/lib64/dri")  # fmt: skip
MESA_PACKAGES = "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"


def check_cpu_egl(drivers: Sequence[str] = MESA_DRIVERS) -> Check:
    """Mesa's EGL and its llvmpipe driver (swrast_dri.so), which habitat-sim renders
    through with gpu_device_id -1."""
    egl, mesa = ctypes.util.find_library("EGL"), ctypes.util.find_library("EGL_mesa")
    candidates = [os.path.join(d, "swrast_dri.so") for d in drivers]
    swrast = next((p for p in candidates if os.path.isfile(p)), None)
    if egl and mesa and swrast:
        return Check("EGL (CPU)", True, f"{egl}, {mesa}, {swrast}: rendering on the CPU")
    lacking = [name for name, found in (("libEGL", egl), ("Mesa's libEGL_mesa", mesa),
                                        ("Mesa's swrast_dri.so", swrast)) if not found]  # fmt: skip
    return Check("EGL (CPU)", False, f"no {', '.join(lacking)}; install {MESA_PACKAGES}")


def check_benchmark(bench: Benchmark, split: str, data_root: str) -> list[Check]:
    """The episode file, the VLN gt file and every scene the episodes name."""
    data_root = os.path.abspath(data_root)
    path = os.path.join(data_root, bench.data_path.format(split=split))
    name = f"{bench.name} {split}"
    if not os.path.isfile(path):
        return [Check(f"{name} episodes", False, f"put {DATA_HELP[bench.name]} at {path}")]
    checks = [Check(f"{name} episodes", True, path)]
    if bench.kind == "vln":
        gt = datasets.gt_file(path)
        checks.append(Check(f"{name} ground truth", gt is not None, gt or
                            f"nDTW needs it: put {datasets.gt_path(path)} there "
                            "(it comes with the episodes)"))  # fmt: skip
    try:
        episodes = datasets.load_episodes(path)
    except datasets.DataError as exc:
        return [*checks, Check(f"{name} scenes", False, str(exc))]
    scenes_dir = os.path.join(data_root, bench.scenes_dir)
    missing = datasets.missing_scenes(episodes, scenes_dir, data_root)
    help_text = SCENE_HELP[bench.kind]
    detail = (f"{len(missing)} scene file(s) missing, first {missing[0][1]}; put {help_text} "
              f"under {scenes_dir}" if missing else f"{len(episodes)} episodes, all under "
              f"{scenes_dir}")  # fmt: skip
    return [*checks, Check(f"{name} scenes", not missing, detail)]


def run_checks(
    data_root: str = ".",
    benchmarks: Sequence[str] = tuple(BENCHMARKS),
    split: str = "val_unseen",
    importer: Callable = importlib.import_module,
    exact_dtw: bool = False,
    gpu_device_id: int = 0,
) -> list[Check]:
    """Every check, in the order a user fixes them. ObjectNav always uses the `val` split;
    VLN needs fastdtw for nDTW unless `exact_dtw`; `gpu_device_id` -1 checks CPU EGL."""
    sim = check_module("habitat_sim", HABITAT_SIM, importer)
    lab = check_module("habitat", HABITAT_LAB, importer)
    checks = [check_python(), check_module("numpy", "pip install numpy", importer),
              check_module("msgpack", "pip install msgpack", importer)]  # fmt: skip
    if not exact_dtw and any(BENCHMARKS[b].kind == "vln" for b in benchmarks):
        checks.append(check_module("fastdtw", FASTDTW, importer))
    checks += [sim, lab]
    match = check_versions_match(sim, lab)
    checks += [match] if match else []
    checks.append(check_gpu(gpu_device_id=gpu_device_id))
    for name in benchmarks:
        bench = BENCHMARKS[name]
        checks += check_benchmark(bench, "val" if bench.kind == "objectnav" else split, data_root)
    return checks


def report(checks: Sequence[Check]) -> str:
    """One line per check, then a summary line."""
    missing = sum(not c.ok for c in checks)
    summary = "all present" if not missing else f"{missing} missing"
    return "\n".join([c.line() for c in checks] + [summary])
