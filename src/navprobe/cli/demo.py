"""`navprobe demo`: the agent on one built-in VLN and one ObjectNav episode, offline.

Episodes are generated on the fly and saved (official formats) beside the results;
the scripted reasoner plays them, printing progress per decision and the metrics. Each
episode's HTML page is then written (OUT/<kind>/report/site), and the demo ends by
saying how to open the pages and what to try next.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console

from navprobe import DEFAULT_SEED
from navprobe.cli import outputs
from navprobe.cli.errors import fail, user_errors
from navprobe.cli.interrupts import stopped

console = Console(emoji=False)


def demo(
    out: Path = typer.Option(Path("runs/demo"), help="where episodes, traces and pictures go"),
    seed: int = typer.Option(DEFAULT_SEED, help="seed of the generated houses and episodes"),
    reasoner: str = typer.Option("scripted", help="scripted | random (offline reasoners)"),
    report: bool = typer.Option(True, help="write each episode's HTML page"),
    force: bool = outputs.FORCE,
) -> None:
    """Run the agent on a built-in VLN episode and a built-in ObjectNav episode."""
    if seed < 0:
        raise fail(f"--seed must be >= 0, got {seed}")
    if reasoner not in ("scripted", "random"):
        raise fail(f"--reasoner must be scripted or random for the demo, got {reasoner!r}")
    from navprobe.agent.config import AgentConfig
    from navprobe.cli.agent_run import WorldOptions, open_world, run_episode
    from navprobe.episodes import write_objectnav_dataset, write_vln_dataset
    from navprobe.reasoning.factory import ReasonerOptions
    from navprobe.sim.episodes import iter_episodes

    opts, agent = ReasonerOptions(name=reasoner, seed=seed), AgentConfig(detector_seed=seed)
    pages, files = [], []
    with user_errors(), _outside_episodes(out), outputs.claimed(out, outputs.DEMO, force):
        for kind, write in (("vln", write_vln_dataset), ("objectnav", write_objectnav_dataset)):
            episode = next(iter_episodes(kind, 1, seed, two_floor_share=0.3))
            files.append(write([episode], out / "episodes" / kind, "demo")[0])  # the split file
            console.rule(f"{kind} episode ({files[-1]})")
            env = open_world(WorldOptions(), agent)
            try:
                run_episode(episode, f"{files[-1]}#{episode.episode_id}", opts, agent,
                            out / kind, env)  # fmt: skip
            finally:
                env.close()
            if report:
                pages.append(_page(out / kind))
    _next_steps(pages, files[0], out)


@contextmanager
def _outside_episodes(out: Path) -> Iterator[None]:
    """Ctrl-C between the episodes (writing files or pages) stops the demo with one line
    (inside an episode, `run_episode` marks it interrupted)."""
    try:
        yield
    except KeyboardInterrupt as exc:
        stopped(exc, f"what the demo finished is kept in {out}; `make demo` starts it again")


def _page(folder: Path) -> Path:
    """Write the episode page of `folder` (a progress line first: it takes a few seconds)."""
    from navprobe.cli.report import episode_page

    console.print(f"writing the episode page of {folder} ...", markup=False, highlight=False)
    return episode_page(folder)


def _next_steps(pages: list[Path], vln_file: Path, out: Path) -> None:
    """How to open the pages, and three commands to try next."""
    console.rule("next")
    if pages:
        console.print("Open the episode pages in a browser (from disk, no server needed):",
                      markup=False)  # fmt: skip
        for page in pages:
            console.print(f"  {page.resolve().as_uri()}", markup=False, soft_wrap=True)
    tries = (
        ("the random-waypoint baseline on the same VLN episode",
         f"navprobe run --episode {vln_file}#0 --reasoner random --out {out.parent}/random"),
        ("an evaluation of 10 built-in episodes, then its tables and run page",
         f"navprobe eval --dataset builtin:vln:10 --runs 1 --workers 2 --out {out.parent}/eval "
         f"&& navprobe report {out.parent}/eval --html"),
        ("a vision-language model instead of the scripted reasoner (README: Models)",
         "navprobe run --reasoner openai --model-config paper --episode FILE#ID --out DIR"),
    )  # fmt: skip
    console.print("Try next (from .venv/bin):", markup=False)
    for why, command in tries:
        console.print(f"  # {why}\n  {command}", markup=False, highlight=False, soft_wrap=True)
