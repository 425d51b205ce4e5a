"""The leaderboard's tasks: ``conf/task/NAME.yaml``, each one frozen protocol (system and output,
data, noise, inputs, validation split, seeds) and its score.

A task file is plain YAML, read without executing anything (``yaml.safe_load``) and checked key by
key::

    version: 1                 # a change of anything below makes a new version
    doc: what the task fixes and why (one paragraph; its docs page says more)
    protocol: [+experiment=designs_fig3, test_noise=1]   # Hydra overrides every run of it gets
    seeds: [0, 1, 2, 3, 4]
    score_states: [x1, x3]     # the states the observer must estimate (the unmeasured ones)
    model: true                # whether the model-based filters have the system's equations here

The protocol is a list of overrides as ``python -m bench.run`` takes them; each run of the task
adds its method, the method's setting from its search grid and its seed. Where a task's protocol
is a study's (the same experiment file and values), its runs have the study's run ids, and the
leaderboard reuses the study's rows. :func:`Task.digest` hashes what the task fixes; the shipped
leaderboard records it beside the version, so that a task changed without a new version is
caught (:func:`check_versions`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import yaml

from bench.config.registry import options
from bench.records import ConfigError, did_you_mean

KEYS = ("version", "doc", "protocol", "seeds", "score_states", "model")
MAX_TASK_FILE = 64 << 10  # bytes: a task is a few lines


@dataclass(frozen=True)
class Task:
    name: str
    version: int
    doc: str
    protocol: tuple[str, ...]
    seeds: tuple[int, ...]
    score_states: tuple[str, ...]
    model: bool = True

    def digest(self) -> str:
        """12 hex digits of what the task fixes (its protocol, seeds and score), not its prose."""
        fixed = {"protocol": list(self.protocol), "seeds": list(self.seeds), "score": list(self.score_states)}
        return hashlib.sha256(json.dumps(fixed, sort_keys=True).encode()).hexdigest()[:12]

    @property
    def label(self) -> str:
        """``NAME@vVERSION``: how a row names the task it was scored on."""
        return f"{self.name}@v{self.version}"


def _fail(path: Path, what: str) -> ConfigError:
    return ConfigError(f"task {path.stem} ({path}): {what}")


def read_task(path: Path) -> Task:
    """One task file, checked: every key known and of its type (one line naming the key)."""
    if path.stat().st_size > MAX_TASK_FILE:
        raise _fail(path, f"larger than {MAX_TASK_FILE} bytes; a task is a few lines")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise _fail(path, f"not readable YAML ({type(exc).__name__})") from None
    if not isinstance(raw, dict):
        raise _fail(path, "must be a mapping of " + ", ".join(KEYS))
    for key in raw:
        if key not in KEYS:
            raise _fail(path, f"unknown key {key!r}{did_you_mean(str(key), KEYS)}; allowed: {', '.join(KEYS)}")
    for key in ("version", "protocol", "seeds", "score_states"):
        if key not in raw:
            raise _fail(path, f"{key}: missing")
    version, protocol, seeds, states = raw["version"], raw["protocol"], raw["seeds"], raw["score_states"]
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise _fail(path, f"version: must be an integer >= 1, got {version!r}")
    if not isinstance(protocol, list) or not all(isinstance(o, str) and "=" in o for o in protocol):
        raise _fail(path, "protocol: must be a list of overrides KEY=VALUE")
    if any(o.split("=", 1)[0].lstrip("+~") in ("seed", "method", "results_dir") for o in protocol):
        raise _fail(path, "protocol: the seed, the method and the folder are the leaderboard's, not the task's")
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise _fail(path, f"seeds: must be a non-empty list of integers >= 0, got {seeds!r}")
    if not isinstance(states, list) or not states or not all(isinstance(s, str) for s in states):
        raise _fail(path, f"score_states: must be a non-empty list of state names, got {states!r}")
    model = raw.get("model", True)
    if not isinstance(model, bool):
        raise _fail(path, f"model: must be true or false, got {model!r}")
    return Task(path.stem, version, str(raw.get("doc", "")).strip(), tuple(protocol), tuple(seeds),
                tuple(states), model)


def tasks(searchpath: Iterable[str] = ()) -> dict[str, Task]:
    """Every task of ``conf/task/`` (and of the folders of ``hydra.searchpath``), by name."""
    return {name: read_task(path) for name, path in options("task", searchpath).items()}


def select(names: Iterable[str] | None, searchpath: Iterable[str] = ()) -> list[Task]:
    """The named tasks (all, for ``None``); an unknown name is one line with a "did you mean"."""
    known = tasks(searchpath)
    if names is None:
        return list(known.values())
    out = []
    for name in names:
        if name not in known:
            raise ConfigError(f"task={name}: unknown task{did_you_mean(name, known)}; allowed: {', '.join(known)}")
        out.append(known[name])
    return out


def check_versions(shipped: dict[str, tuple[int, str]], current: Iterable[Task]) -> list[str]:
    """One line per task whose file changed what it fixes without a new version: ``shipped``
    maps a task's name to the version and digest the shipped leaderboard recorded."""
    out = []
    for task in current:
        if task.name in shipped:
            version, digest = shipped[task.name]
            if version == task.version and digest != task.digest():
                out.append(f"task {task.name}: its protocol, seeds or score changed but its version is still "
                           f"{version}; give it version {version + 1}")
    return out


def task_page(task: Task) -> str:
    """The docs page of a task (``docs/tasks/NAME.md``, written by the docs build): what it
    fixes, as its file says it."""
    protocol = " ".join(task.protocol)
    return "\n".join([
        f"# Task `{task.name}` (version {task.version})", "", task.doc, "",
        "| | |", "|---|---|",
        f"| protocol | `{protocol}` |",
        f"| seeds | {', '.join(map(str, task.seeds))} |",
        f"| scored states | {', '.join(task.score_states)} (the score averages their test RMSE over the constant "
        "predictor's) |",
        f"| model-based filters | {'told the system' + chr(39) + 's equations' if task.model else 'not applicable: no model'} |",
        f"| digest | `{task.digest()}` (of the protocol, seeds and score: a change needs a new version) |", "",
        "Every run of the task is", "",
        f"```\npython -m bench.run {protocol} method=METHOD [its search grid's setting] seed=SEED\n```", "",
        f"Its file is `conf/task/{task.name}.yaml`; `python -m bench.score method=NAME task={task.name}` scores an "
        "observer on it ([the leaderboard](../leaderboard.md)).", ""])


def tasks_table(current: Iterable[Task]) -> str:
    """The docs' list of every task: name (linked to its page), version, protocol and scored states."""
    lines = ["| task | version | protocol | scored states |", "|---|---|---|---|"]
    lines += [f"| [{t.name}]({t.name}.md) | {t.version} | `{' '.join(t.protocol)}` | {', '.join(t.score_states)} |"
              for t in current]
    return "\n".join(lines)
