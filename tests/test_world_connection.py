"""A lost world connection, in process: the episode's outcome counts the decisions its
trace holds, the runner counts failures per environment server and, once it stops,
keeps the rows of the episodes in flight; `eval`'s last line counts errors per kind."""

from __future__ import annotations

import json
from collections.abc import Iterator

from eval_fixtures import SMALL_CAMERA, small_settings, vln_episodes
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import WORLD_CONNECTION, run_one
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.envs.remote import EnvironmentConnectionError
from navprobe.eval.jobs import EpisodeJob, error_row
from navprobe.eval.runner import EvalOutcome, ending_line, evaluate
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.random_policy import RandomReasoner

ADDRESS = "remote://127.0.0.1:7001"


class DyingWorld(BuiltinEnv):
    """A world whose server goes away at its `turns`-th turn."""

    def __init__(self, turns: int):
        super().__init__(camera=SMALL_CAMERA)
        self.turns = turns

    def turn(self, degrees, observe=True):
        self.turns -= 1
        if self.turns < 0:
            raise EnvironmentConnectionError(f"environment server {ADDRESS}: turn: connection "
                                             "closed")  # fmt: skip
        return super().turn(degrees, observe)

    def metrics(self):
        if self.turns < 0:
            raise EnvironmentConnectionError(f"environment server {ADDRESS}: metrics: not "
                                             "connected")  # fmt: skip
        return super().metrics()


def test_a_lost_world_mid_episode_counts_the_decisions_its_trace_holds(tmp_path):
    agent = NavProbeAgent(RandomReasoner(3), AgentConfig(max_decisions=6),
                          lambda cats: SensorDetector(cats))  # fmt: skip
    metrics = run_one(DyingWorld(turns=10), vln_episodes(1)[0], agent, tmp_path, {})
    played = [s for s in read_trace(tmp_path) if s["decision"] >= 0]
    assert (metrics["ended_by"], metrics["error_kind"]) == ("error", WORLD_CONNECTION)
    assert metrics["decisions"] == len(played) >= 1
    assert ADDRESS in metrics["error"] and "success" not in metrics
    assert json.loads((tmp_path / "metrics.json").read_text())["decisions"] == len(played)


class TwoServers:
    """Two workers, each on its server: `dead`'s jobs cannot reach it, the others succeed;
    a job starts only when `halted()` is false."""

    workers = 2

    def __init__(self, dead: str, alive: str):
        self.servers, self.started = (dead, alive), 0

    def results(self, jobs: list[EpisodeJob], halted) -> Iterator[dict]:
        pending, in_flight = list(jobs), []
        while pending or in_flight:
            while pending and len(in_flight) < self.workers and not halted():
                in_flight.append((pending.pop(0), self.servers[self.started % 2]))
                self.started += 1
            if halted():
                pending.clear()
            job, world = in_flight.pop(0)
            if world == self.servers[0]:
                message = f"environment server {world}: reset: cannot connect (refused)"
                yield {**error_row(job, message, kind=WORLD_CONNECTION), "world": world}
            else:
                yield {**error_row(job, ""), "status": "done", "success": True, "world": world}

    def close(self) -> None:
        pass


def test_failures_count_per_server_and_the_jobs_in_flight_keep_their_rows(tmp_path):
    dead, alive = "remote://127.0.0.1:7001", "remote://127.0.0.1:7002"
    executor = TwoServers(dead, alive)
    outcome = evaluate([small_settings(tmp_path)], vln_episodes(8), 1, tmp_path, executor,
                       max_connection_failures=2)  # fmt: skip
    assert outcome.abort_kind == WORLD_CONNECTION
    assert outcome.aborted.startswith(f"2 episodes in a row could not reach the environment "
                                      f"server {dead} (last: reset: cannot connect")  # fmt: skip
    rows = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert [r["world"] for r in rows] == [dead, alive, dead, alive]  # the last was in flight
    assert executor.started == 4 and outcome.planned == 8
    line = ending_line(outcome)
    assert "episodes ended by error: 2 of 8 (2 world_connection), 4 not run" in line
    assert line.endswith("when the server answers again, rerun the same command with "
                         "--retry-errors")  # fmt: skip


def test_the_last_line_counts_errors_of_every_kind_and_is_none_without_them():
    outcome = EvalOutcome(planned=5)
    assert ending_line(outcome) is None
    for kind in ("crash", "model", "crash"):
        outcome.tally.add({"status": "error", "error_kind": kind})
    outcome.tally.add({"status": "done", "success": True})
    assert ending_line(outcome) == ("episodes ended by error: 3 of 5 (2 crash, 1 model), 1 not "
                                    "run; fix that, then rerun the same command with "
                                    "--retry-errors")  # fmt: skip
