"""`navprobe sim ...`: generate episodes and render houses of the built-in simulator."""

from __future__ import annotations

import math
from contextlib import ExitStack
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from navprobe import DEFAULT_SEED
from navprobe.cli import outputs
from navprobe.cli.errors import fail, user_errors
from navprobe.cli.interrupts import stopped

app = typer.Typer(help="The built-in simulator: episodes and renders.", no_args_is_help=True)
console = Console(emoji=False)
AGENT = (220, 30, 30)  # the agent's mark on the plan, RGB


@app.command()
def episodes(
    kind: str = typer.Option(..., help="vln or objectnav"),
    count: int = typer.Option(..., help="number of episodes"),
    seed: int = typer.Option(DEFAULT_SEED, help="seed of the houses and episodes"),
    out: Path = typer.Option(..., help="dataset folder (the split goes to OUT/SPLIT)"),
    split: str = typer.Option("val", help="split name used in the file names"),
    two_floor_share: float = typer.Option(0.3, help="share of houses with a second floor"),
    force: bool = outputs.FORCE,
) -> None:
    """Generate episodes in the official formats (VLN-CE R2R, or HM3D ObjectNav)."""
    _check_episode_options(kind, count, seed, split)
    from navprobe.episodes import write_objectnav_dataset, write_vln_dataset
    from navprobe.sim.episodes import iter_episodes

    write = write_vln_dataset if kind == "vln" else write_objectnav_dataset
    with user_errors(), outputs.claimed(out / split, outputs.EPISODES, force):
        eps = []
        try:
            with _progress() as bar:
                task = bar.add_task(f"{kind} episodes", total=count)
                for ep in iter_episodes(kind, count, seed, two_floor_share):
                    eps.append(ep)
                    bar.advance(task)
        except KeyboardInterrupt as exc:
            kept = f"wrote {write(eps, out, split)[0]}" if eps else "no episode was finished"
            stopped(
                exc,
                f"{len(eps)} of {count} episodes finished, {kept}; the same command with "
                "--force makes them all (the first ones again, identically)",
            )
        paths = write(eps, out, split)
    for p in paths:
        console.print(f"wrote {p}")
    houses = sorted({e.scene_id.split("/")[-1] for e in eps})
    console.print(f"houses: {', '.join(houses)} (house_s<N>_f<F> is `sim render --seed N "
                  "--floors F`; the k-th house of --seed S is N = S*10000 + k)", markup=False,
                  highlight=False, soft_wrap=True)  # fmt: skip


@app.command("export-habitat")
def export_habitat(
    kind: str = typer.Option(..., help="vln (R2R-CE files), rxr (RxR-CE files) or objectnav"),
    count: int = typer.Option(..., help="number of episodes"),
    seed: int = typer.Option(DEFAULT_SEED, help="seed of the houses and episodes"),
    out: Path = typer.Option(..., help="Habitat data root: OUT/data/{scene_datasets,datasets}"),
    split: str = typer.Option("val", help="split name used in the folders and file names"),
    two_floor_share: float = typer.Option(0.3, help="share of houses with a second floor"),
    force: bool = outputs.FORCE,
) -> None:
    """Export episodes and their houses as a Habitat data root for the Habitat server.

    Houses become glTF scenes under OUT/data/scene_datasets/builtin, episodes VLN-CE R2R
    or RxR (English) or HM3D ObjectNav v2 files where habitat-lab's benchmark configs
    look for them; serve them with `python -m navprobe_envkit.habitat --config
    r2r|rxr|objectnav --split SPLIT --data-root OUT`. The kinds can share one root.
    """
    from navprobe.sim import habitat_export
    from navprobe.sim.episodes import iter_episodes

    if kind not in habitat_export.KINDS:
        raise fail(f"--kind must be one of {', '.join(habitat_export.KINDS)}, got {kind!r}")
    _check_episode_options(habitat_export.episode_kind(kind), count, seed, split)
    folder = habitat_export.episode_folder(out, kind, split)
    with user_errors(), outputs.claimed(folder, outputs.EPISODES, force), _progress() as bar:
        task = bar.add_task(f"{kind} episodes", total=count)
        eps = []
        for ep in iter_episodes(habitat_export.episode_kind(kind), count, seed, two_floor_share):
            eps.append(ep)
            bar.advance(task)
        houses = bar.add_task("house scenes", total=len({e.scene_id for e in eps}))
        with ExitStack() as scenes:  # each house's folder claimed as the episodes' is
            for scene in habitat_export.scene_folders(eps, out):
                scenes.enter_context(outputs.claimed(scene, outputs.SCENE, force))
            paths = habitat_export.export(kind, eps, out, split, lambda _: bar.advance(houses))
    scenes = [p for p in paths if p.name.endswith(".stage_config.json")]
    console.print(f"wrote {len(scenes)} house scenes under {out / habitat_export.SCENES_DIR}")
    for p in paths:
        if p.suffix != ".glb" and not p.name.endswith((".stage_config.json", ".semantic.txt")):
            console.print(f"wrote {p}")
    config = habitat_export.SERVER_CONFIG[kind]
    console.print(f"serve it: python -m navprobe_envkit.habitat --config {config} "
                  f"--split {split} --data-root {out} --gpu -1   (--gpu 0 with a GPU)")  # fmt: skip


def _check_episode_options(kind: str, count: int, seed: int, split: str) -> None:
    if kind not in ("vln", "objectnav"):
        raise fail(f"--kind must be vln or objectnav, got {kind!r}")
    if count < 1:
        raise fail(f"--count must be >= 1, got {count}")
    if seed < 0:
        raise fail(f"--seed must be >= 0, got {seed}")
    if not split or not all(c.isalnum() or c in "-_" for c in split):
        raise fail(f"--split must be a name of letters, digits, - and _, got {split!r}")


@app.command()
def scenarios(
    out: Path = typer.Option(..., help="dataset folder: OUT/vln/SPLIT and OUT/objectnav/SPLIT"),
    split: str = typer.Option("scenarios", help="split name used in the file names"),
    force: bool = outputs.FORCE,
) -> None:
    """Write the purpose-written scenario episodes (sim/scenarios.py) as episode files.

    VLN ids are numbers (the R2R format's), in the order of the scenarios; the
    scenario's name stays in each episode's info; also `builtin:scenario:<name>`.
    """
    if not split or not all(c.isalnum() or c in "-_" for c in split):
        raise fail(f"--split must be a name of letters, digits, - and _, got {split!r}")
    import dataclasses

    from navprobe.episodes import write_objectnav_dataset, write_vln_dataset
    from navprobe.sim.scenarios import scenario_set

    with user_errors(), ExitStack() as stack:
        paths = []
        for kind, write in (("vln", write_vln_dataset), ("objectnav", write_objectnav_dataset)):
            stack.enter_context(outputs.claimed(out / kind / split, outputs.EPISODES, force))
            eps = list(scenario_set(kind))
            if kind == "vln":
                eps = [dataclasses.replace(e, episode_id=str(k), trajectory_id=k)
                       for k, e in enumerate(eps)]  # fmt: skip
            for e in eps:
                console.print(f"{kind} #{e.episode_id} {e.info['scenario']}: "
                              f"{escape(e.task_goal())}")  # fmt: skip
            paths += write(eps, out / kind, split)
    for p in paths:
        console.print(f"wrote {p}")


@app.command()
def render(
    seed: int = typer.Option(
        DEFAULT_SEED,
        help="house seed N (house_sN; the houses of `sim episodes --seed S` are N = S*10000 + k)",
    ),
    out: Path = typer.Option(..., help="output folder"),
    floors: int = typer.Option(0, help="1 or 2 floors; 0 draws it from the seed"),
    width: int = typer.Option(960, help="image width, pixels"),
    height: int = typer.Option(540, help="image height, pixels"),
    force: bool = outputs.FORCE,
) -> None:
    """Render a 4-view panorama (RGB, depth, ids) in a house, and its floor plan."""
    if seed < 0:
        raise fail(f"--seed must be >= 0, got {seed}")
    if floors not in (0, 1, 2):
        raise fail(f"--floors must be 0, 1 or 2, got {floors}")
    from navprobe.cli.pictures import save_panorama, save_plan
    from navprobe.core.camera import CameraConfig
    from navprobe.sim.house import generate_house
    from navprobe.sim.simulator import SimConfig, Simulator

    with user_errors():
        camera = CameraConfig(width=width, height=height)
    with user_errors(), outputs.claimed(out, outputs.RENDER, force):
        house = generate_house(seed, floors or None)
        sim = Simulator(house, SimConfig(camera=camera))
        living = next(r for r in house.rooms if r.type == "living_room")
        x, z = sim.grid.snap(*living.rect.center, living.floor)
        sim.reset((x, 0.0, z), yaw=math.pi / 4)
        written = save_panorama(sim, out, "panorama")
        agent = [(sim.pose.position, 0, "agent", AGENT)]
        legend = [("dot", AGENT, "agent: where the panorama was rendered")]
        written.append(save_plan(house, out / "plan.png", marks=agent, legend=legend))
        sim.close()
    console.print(f"house {house.spec.scene_id}: {len(house.rooms)} rooms, "
                  f"{len(house.objects)} objects, {len(house.scene)} boxes")  # fmt: skip
    for p in written:
        console.print(f"wrote {p}")


@app.command()
def oracle(
    episode: str = typer.Option(..., help="episode file, optionally FILE#EPISODE_ID"),
    out: Path = typer.Option(Path("runs/oracle"), help="where pictures go"),
    force: bool = outputs.FORCE,
) -> None:
    """Run the simulator's shortest-path follower on a built-in episode; print metrics."""
    from navprobe.cli.oracle import check_builtin, oracle_report
    from navprobe.episodes import load_episode

    with user_errors():
        spec = check_builtin(load_episode(episode))
    with user_errors(), outputs.claimed(out, outputs.ORACLE, force):
        console.print(f"[bold]{spec.kind}[/] {spec.scene_id} #{spec.episode_id}: "
                      f"{escape(spec.task_goal())}")  # fmt: skip
        _, pictures = oracle_report(spec, out)
    for p in pictures:
        console.print(f"wrote {p}")


def _progress() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeRemainingColumn(), console=console, transient=False)  # fmt: skip
