"""The evaluation protocol around the engine: which episodes, which process runs which, what is
already done, where results go, and the top-down videos.

- :func:`select_episodes`: ``per_combination`` episodes per target combination, spread over the
  houses, extended (not reshuffled) when more are asked for.
- :func:`split_by_house`: the episodes of one run split between worker processes, whole houses
  each (a house's scene is built once), balanced by episode count.
- :class:`ResultsLog`: results.jsonl (one record per episode and stop mode) appended as episodes
  end, so a killed run loses at most the episodes in flight; records made on another version of
  an episode are dropped on resume; workers write ``results.part<k>.jsonl``, merged at the end.
- :class:`SittingLog`: sittings.jsonl, each worker's elapsed time and work so far, appended
  every minute, so the wall time of a run that spans several sittings — some stopped before
  their end — is known (:func:`sitting_times`).
- :func:`run_workers`: the parts in spawned processes (one per core by default; each runs torch
  on one thread, so a busy machine slows the run in proportion to the cores taken).
- :class:`Recorder`: a video per recorded episode — predicted semantics with the path and goals
  | σ of the targets | the ground truth.

Episodes are duck-typed (``episode_id``, ``scene_id``, ``object_categories``, ``info``), as are
the results (dicts with ``episode_id``, ``oracle_stop``, ``geodesic_distance_m``).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
import traceback
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mjnav.files import atomic_path, read_jsonl, write_jsonl
from mjnav.task.report import result_key, unique_results
from policy.engine import Job


def select_episodes(episodes: list, per_combination: int, limit: int) -> list:
    """``per_combination`` episodes of each target combination, the scenes taken in turn and
    the starting scene moved on by one from one combination to the next (so a small set still
    spans the houses, and a larger ``per_combination`` extends a smaller one's selection: a run
    resumed with more episodes keeps what it has); then at most ``limit``."""
    if per_combination > 0:
        by_combo: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
        for e in episodes:
            by_combo["+".join(sorted(e.object_categories))][e.scene_id].append(e)
        chosen, turn = [], 0
        for combo in sorted(by_combo):
            lists = [by_combo[combo][s] for s in sorted(by_combo[combo])]
            picked, depth = [], 0
            while len(picked) < per_combination and depth < max(map(len, lists)):
                for j in range(len(lists)):
                    s = lists[(turn + j) % len(lists)]
                    if depth < len(s) and len(picked) < per_combination:
                        picked.append(s[depth])
                depth += 1
            turn += 1  # so a larger per_combination extends a smaller one's selection
            chosen += picked
        episodes = chosen
    return episodes[:limit] if limit > 0 else episodes


def split_by_house(
    items: list, parts: int, scene_of: Callable = lambda e: e.scene_id
) -> list[list]:
    """``items`` in ``parts`` lists of whole houses, the largest houses first onto the least
    loaded part; each list keeps the items' order."""
    by_scene: dict[str, list] = defaultdict(list)
    for it in items:
        by_scene[scene_of(it)].append(it)
    load, owner = [0] * parts, {}
    for scene in sorted(by_scene, key=lambda s: (-len(by_scene[s]), s)):
        k = int(np.argmin(load))
        owner[scene] = k
        load[k] += len(by_scene[scene])
    out: list[list] = [[] for _ in range(parts)]
    for it in items:
        out[owner[scene_of(it)]].append(it)
    return out


def read_records(path: Path) -> tuple[list[dict], bool]:
    """The records of a jsonl file and whether every line parsed (a run killed mid-write leaves
    a torn last line): :func:`mjnav.files.read_jsonl`."""
    return read_jsonl(path)


class ResultsLog:
    """``folder``/results.jsonl and the parts of its workers (see the module docstring)."""

    def __init__(self, folder: Path, part: int | None = None):
        self.folder = Path(folder)
        self.path = self.folder / ("results.jsonl" if part is None else f"results.part{part}.jsonl")

    def files(self) -> list[Path]:
        return [self.folder / "results.jsonl", *sorted(self.folder.glob("results.part*.jsonl"))]

    def records(self) -> list[dict]:
        """Every record of the log and its parts; a key twice is refused (DuplicateRecords)."""
        return unique_results([r for f in self.files() for r in read_records(f)[0]], str(self.path))

    def resume(self, episodes: list) -> set[tuple[str, bool]]:
        """The (episode_id, oracle_stop) already done, after dropping the records made on
        another version of one of ``episodes`` (their shortest route differs: an older episode
        file or format) — those are run again. Files with a torn line are rewritten clean."""
        d = {e.episode_id: float(e.info["geodesic_distance"]) for e in episodes}
        done, dropped = set(), 0
        for f in self.files():
            records, clean = read_records(f)
            fresh = [
                r
                for r in records
                if r["episode_id"] not in d
                or abs(r["geodesic_distance_m"] - d[r["episode_id"]]) < 1e-6
            ]
            dropped += len(records) - len(fresh)
            if len(fresh) < len(records) or not clean:
                write_jsonl(f, fresh)
            done |= {result_key(r) for r in fresh}
        if dropped:
            print(
                f"{self.folder}: {dropped} results were made on other versions of these "
                "episodes (another shortest route); running them again"
            )
        return done

    def append(self, record: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()

    def merge_parts(self) -> list[dict]:
        """Fold the workers' part files into results.jsonl (atomically), delete them; returns
        every record."""
        records = self.records()
        write_jsonl(self.folder / "results.jsonl", records)
        for f in self.folder.glob("results.part*.jsonl"):
            f.unlink()
        return records


class SittingLog:
    """``folder``/sittings.jsonl: one line per worker every ``every_s`` seconds (and its last,
    ``done``) with the seconds since the worker started in this sitting and the records,
    env-steps and episode steps it finished — a run stopped by a session's end, a kill or a
    crash still says how long it ran (to within ``every_s``), and a resumed run adds a sitting.
    Workers of one sitting share its id (``sitting``: when the run started); lines are short
    single appends, so workers may write the one file at once."""

    name = "sittings.jsonl"

    def __init__(
        self, folder: Path, sitting: str, part: int | None, every_s: float = 60.0, clock=None
    ):
        self.path = Path(folder) / self.name
        self.sitting, self.part, self.every_s = sitting, part, every_s
        self.clock = clock or time.perf_counter
        self.t0 = self.clock()
        self.last = self.t0
        # a line torn by a kill ends the file without its newline: end it, or this sitting's
        # first line would be glued to it (workers doing this at once leave an empty line)
        if self.path.exists() and self.path.stat().st_size:
            with open(self.path, "rb") as f:
                f.seek(-1, os.SEEK_END)
                torn = f.read(1) != b"\n"
            if torn:
                with open(self.path, "a") as f:
                    f.write("\n")

    def update(self, records: int, env_steps: int, job_steps: int, done: bool = False) -> None:
        now = self.clock()
        if not done and now - self.last < self.every_s:
            return
        self.last = now
        line = {
            "sitting": self.sitting,
            "part": self.part,
            "elapsed_s": round(now - self.t0, 1),
            "records": records,
            "env_steps": env_steps,
            "job_steps": job_steps,
            "done": done,
        }
        with open(self.path, "a") as f:
            f.write(json.dumps(line) + "\n")


def new_sitting() -> str:
    """A sitting's id: the UTC time it started (to the second) and the starting process's id."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()) + f"+{os.getpid()}"


def sitting_times(folder: Path) -> list[dict]:
    """Each sitting of ``folder``'s run, in order: its wall time (its slowest worker's last
    line), the records, env-steps and episode steps its workers finished, and whether all of
    them reached their end (``done``; False: stopped before, its wall time is up to its last
    line). Empty without a sittings.jsonl; torn lines are skipped."""
    path = Path(folder) / SittingLog.name
    if not path.exists():
        return []
    last: dict[str, dict] = {}  # sitting -> part -> its latest line
    for line in path.read_text().splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:  # torn by a kill (or empty)
            continue
        part = last.setdefault(r["sitting"], {})
        if r["part"] not in part or r["elapsed_s"] >= part[r["part"]]["elapsed_s"]:
            part[r["part"]] = r
    out = []
    for sitting, parts in last.items():
        rows = list(parts.values())
        out.append(
            {
                "sitting": sitting,
                "workers": len(rows),
                "wall_s": max(r["elapsed_s"] for r in rows),
                **{k: sum(r[k] for r in rows) for k in ("records", "env_steps", "job_steps")},
                "done": all(r["done"] for r in rows),
            }
        )
    return out


class WorkerFailed(RuntimeError):
    """An evaluation worker process failed; the message holds its traceback."""


def _entry(conn, target, args) -> None:
    try:
        target(*args)
        conn.send(("ok", None))
    except BaseException as e:  # noqa: BLE001 - reported to the parent
        conn.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    finally:
        conn.close()


def run_workers(target: Callable, args_per_worker: list[tuple]) -> None:
    """``target(*args)`` for each args tuple, in spawned processes at once (``target`` must be
    importable: a module-level function); raises WorkerFailed with the first failure's
    traceback after stopping the others."""
    ctx = mp.get_context("spawn")
    procs = []
    for args in args_per_worker:
        parent, child = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_entry, args=(child, target, args), daemon=False)
        p.start()
        child.close()
        procs.append((p, parent))
    failure = None
    try:
        for k, (p, conn) in enumerate(procs):
            try:
                status, payload = conn.recv()
            except EOFError:
                p.join()
                status, payload = "error", f"worker {k} died (exit code {p.exitcode})"
            if status == "error" and failure is None:
                failure = f"evaluation worker {k} failed: {payload}"
                for q, _ in procs:
                    if q.is_alive() and q is not p:
                        q.terminate()
                break
    finally:
        for p, conn in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
                p.join()
            conn.close()
    if failure:
        raise WorkerFailed(failure)


class Recorder:
    """Top-down frames of recorded episodes: predicted semantics (path, goals) | σ | truth;
    ``finish(job)`` writes the episode's MP4 (+ its last frame as PNG)."""

    def __init__(self, out: Path, palette: np.ndarray, scale: int = 3):
        self.out, self.palette, self.scale = Path(out), palette, scale
        self.frames: dict[tuple, list[np.ndarray]] = defaultdict(list)
        self.paths: dict[tuple, list[np.ndarray]] = defaultdict(list)

    @staticmethod
    def name(job: Job) -> str:
        episode_id, oracle_stop = job.key
        return f"{episode_id}_{'oracle' if oracle_stop else 'own'}stop"

    def sweep(self) -> None:
        """Remove the temp files of videos a killed run was writing."""
        for stale in self.out.glob(".video_*.tmp.mp4"):
            stale.unlink(missing_ok=True)

    def __call__(self, gid: int, job: Job, agent, view) -> None:
        import cv2

        frame, key = job.truth.frame, job.key
        self.paths[key].append(view["pose"][:2])
        pred = self.palette[view["mu"].argmax(0)]
        targets = job.targets
        sig = view["sigma"][targets].max(0) if targets else np.zeros(frame.shape)
        sig = cv2.applyColorMap(
            (255 * np.clip(sig / max(sig.max(), 1e-6), 0, 1)).astype(np.uint8), cv2.COLORMAP_VIRIDIS
        )[..., ::-1]
        truth = self.palette[job.truth.mu.argmax(0)]
        panels = []
        for img in (pred, sig, truth):
            img = np.ascontiguousarray(
                cv2.resize(
                    img[::-1], None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_NEAREST
                )
            )
            h = img.shape[0]

            def px(xy, h=h):
                rc = (np.asarray(xy) - frame.origin) / frame.cell_m
                return int(rc[0] * self.scale), int(h - rc[1] * self.scale)

            pts = np.array([px(p) for p in self.paths[key]], np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], False, (255, 255, 255), 1)
            for c in agent.path:
                cv2.circle(img, px(frame.world(c.cell)), 5, (255, 0, 0), 2)
            cv2.circle(img, px(view["pose"][:2]), 4, (255, 255, 0), -1)
            panels.append(img)
        self.frames[key].append(np.concatenate(panels, 1))

    def finish(self, job: Job) -> Path | None:
        import cv2

        frames = self.frames.pop(job.key, None)
        self.paths.pop(job.key, None)
        if not frames:
            return None
        path = self.out / f"video_{self.name(job)}.mp4"
        h, w = frames[0].shape[:2]
        with atomic_path(path) as tmp:  # (.video_*.<pid>.tmp.mp4 until it is whole)
            vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), 10, (w, h))
            for f in frames:
                vw.write(np.ascontiguousarray(f[..., ::-1]))
            vw.release()
        cv2.imwrite(str(path.with_suffix(".png")), frames[-1][..., ::-1])
        return path
