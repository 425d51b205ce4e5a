"""What a result is: hashes of the resolved config and of the source code that computes it.

A run's identity is its resolved records (paths and bookkeeping keys left out), the versions of
the libraries that shape its numbers (:data:`NUMERIC_LIBRARIES`), and the hash of the source
files that compute its numbers: its system's, its method's and observer's, and the pipeline's
stages, each module's own file and every module it imports (found by reading their ``import``
statements) that belongs to this suite, to the package of a system or method class, or to a
user's folder, wherever the code lives (a checkout, an editable install or a wheel in
site-packages). The standard library and the other installed packages are the environment,
recorded by their version columns.

Two things keep the identity to what computes the numbers:

- The modules in :data:`NOT_NUMERIC` are neither hashed nor followed: the config layer (a run's
  resolved config is hashed by value instead), the store's bookkeeping (the table, paths,
  seals, these hashes), timings, the commands, the studies and the sweep's scheduling.
- Files are hashed by their syntax tree less what cannot change a number: docstrings, the
  messages of ``raise`` and ``assert``, and the arguments of ``print`` and ``warnings.warn``.
  A README edit, a commit, a comment, a docstring, a help text or an error message changes
  nothing; an edit of a system's ``f``, committed or not, changes the ids of that system's runs
  and the keys of their caches.

Each cache entry is keyed by exactly what produced it:

- a trajectory: the system (class, parameters), its source, the simulation's source, the
  initial conditions and the grid (:func:`bench.data.simulate.simulate`);
- a fit: the training identity (``bench.config.identity.training_id``: the run's identity
  less its test environment) with the sources of the system, the data pipeline and the method;
- a certificate: the weights' bytes, the points of the lower bound and the certificate's source.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import json
import os
import sys
import sysconfig
from collections.abc import Iterable
from pathlib import Path
from typing import Any

# The pipeline's stages: a run's result depends on these modules (and what they import).
DATA_MODULES = ("bench.data.simulate", "bench.data.kkl", "bench.data.datasets")
FIT_MODULES = (*DATA_MODULES, "bench.training.train", "methods.base")
RUN_MODULES = (*FIT_MODULES, "bench.pipeline.execute")
CERTIFICATE_MODULES = ("bench.certificates.lipsdp", "bench.certificates.exact")

# The suite's own top-level packages: hashed wherever they are installed.
PROJECT_PACKAGES = frozenset({"bench", "methods", "systems"})

# The suite's modules (and packages, with everything under them) that compute no number of a
# run: a run imports them, but its identity neither hashes nor follows them. The config layer
# turns the command line into records, whose resolved values are hashed instead.
NOT_NUMERIC = ("bench.config", "bench.records", "bench.store", "bench.stages", "bench.help",
               "bench.commands", "bench.studies", "bench.sweep", "bench.cli", "bench.run")


def numeric(module: str, skip: tuple[str, ...] = ()) -> bool:
    """Whether ``module`` may compute a run's numbers: not in :data:`NOT_NUMERIC` nor in
    ``skip`` (stages a run does not execute, as the certificates of a model-based filter)."""
    return not any(module == m or module.startswith(m + ".") for m in (*NOT_NUMERIC, *skip))

# The libraries whose versions are part of every training's, certificate's and run's identity.
NUMERIC_LIBRARIES = ("torch", "numpy", "scipy", "cvxpy", "filterpy")


@functools.cache
def library_versions() -> dict[str, str]:
    """The installed versions of :data:`NUMERIC_LIBRARIES` (read from their metadata, no import)."""
    from importlib import metadata

    out = {}
    for name in NUMERIC_LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


_ENVIRONMENT = tuple(str(Path(p).resolve()) for p in {
    sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")})


def _module_file(name: str, hashed: frozenset[str] = PROJECT_PACKAGES) -> Path | None:
    """The source file of a module of this suite, of a package in ``hashed`` (top-level names) or
    of a user's folder (``None`` for the standard library, other installed packages, builtins
    and modules that do not exist)."""
    top = name.split(".")[0]
    if name in sys.builtin_module_names or top in sys.stdlib_module_names:
        return None
    ours = top in hashed
    module = sys.modules.get(name)
    origin = getattr(module, "__file__", None) if module is not None else None
    if origin is None and "." in name:
        # Searching for a submodule imports its parent: not done where the answer is known without
        # it (a name in an installed package: scipy.signal's 0.4 s for nothing; a name in a plain
        # module, ``from methods.lbdn import WangManchesterStack``, is that module's attribute).
        if not ours and _installed(top):
            return None
        parent = _module_file(name.rpartition(".")[0], hashed)
        if parent is not None and parent.name != "__init__.py":
            return None
    if origin is None:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError, AttributeError):
            return None
        origin = spec.origin if spec is not None else None
    if not origin or not origin.endswith(".py"):
        return None
    path = Path(origin).resolve()
    if not ours and any(str(path).startswith(env) for env in _ENVIRONMENT):
        return None
    return path


def _installed(top: str) -> bool:
    """Whether the top-level package ``top`` is one of the environment's (found without importing
    it: its search locations)."""
    module = sys.modules.get(top)
    locations = list(getattr(module, "__path__", None) or []) if module is not None else None
    if locations is None:
        try:
            spec = importlib.util.find_spec(top)
        except (ImportError, ValueError, AttributeError):
            return False
        locations = list(spec.submodule_search_locations or []) if spec is not None else []
    return bool(locations) and all(any(str(Path(p).resolve()).startswith(env) for env in _ENVIRONMENT)
                                   for p in locations)


# What this module reads off a source file (its code's digest, the modules it imports) is a
# function of the file's bytes, of this module's own code and of the Python version (its syntax
# trees), so it is kept on disk between processes, keyed by all three: parsing a run's files at
# every command's start costs far more than reading the cache (``python benchmarks/perf.py --only identity``). An
# entry can never be stale; each is sealed with the user's key (:mod:`bench.store.seal`), and one
# whose seal or form does not check is recomputed, as is a cache that cannot be read (it is
# rewritten when it can be). It grows by an entry per new version of a file; deleting it costs one cold
# start.
def _cache_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kkl-bench" / "source-digests.json"


_KEY = f"{sys.version_info[0]}.{sys.version_info[1]}:{hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]}"


_DISK: dict[str, Any] = {}  # key -> entry, as read from the cache (and added to)
_NEW: dict[str, Any] = {}  # the entries this process found, not written yet
_LOADED: list[bool] = []  # (one element once the cache was read)


def _entry_parts(key: str, value: Any) -> tuple[str, str, str]:
    """What an entry's seal covers: its kind of cache, its key and its value."""
    return "source-digest", key, json.dumps(value)


def _valid(key: str, value: Any) -> bool:
    """An entry of the form its kind has: a module's imports a list of names, a code digest a hex string."""
    if key.startswith("imports:"):
        return isinstance(value, list) and all(isinstance(v, str) for v in value)
    return isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value)


def _read_cache() -> dict[str, Any]:
    """The cache's entries whose seal (:mod:`bench.store.seal`: this user's key) checks and whose
    value has its kind's form; any other entry is left out (and recomputed)."""
    from bench.store.seal import sealed

    try:
        data = json.loads(_cache_path().read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {key: entry[0] for key, entry in data.items()
            if isinstance(entry, list) and len(entry) == 2 and _valid(key, entry[0])
            and sealed(entry[1], *_entry_parts(key, entry[0]))}


def _cached(key: str, compute: Any) -> Any:
    if not _LOADED:
        _DISK.update(_read_cache())
        _LOADED.append(True)
    if key not in _DISK:
        _DISK[key] = _NEW[key] = compute()
    return _DISK[key]


def _write_cache() -> None:
    """Add this process's new entries to the cache file (merged with what others wrote since)."""
    from bench.store.seal import seal

    if not _NEW:
        return
    path = _cache_path()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        merged = {**_read_cache(), **_NEW}
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({key: [value, seal(*_entry_parts(key, value))] for key, value in merged.items()}))
        os.replace(tmp, path)
        _NEW.clear()
    except OSError:
        pass


def _source(path: Path) -> tuple[str, str]:
    """A file's text (as Python reads source: newlines translated) and the hash of its bytes."""
    return path.read_text(), hashlib.sha256(path.read_bytes()).hexdigest()


def _imports(path: Path, module: str) -> set[str]:
    """Modules named by the import statements of a file (outside ``if TYPE_CHECKING:``)."""
    text, digest = _source(path)
    return set(_cached(f"imports:{_KEY}:{module}:{digest}", lambda: sorted(_parse_imports(text, path, module))))


def _parse_imports(text: str, path: Path, module: str) -> set[str]:
    tree = ast.parse(text, filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                for orelse in child.orelse:
                    visit(orelse)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")
                    parent = ".".join(parts[: len(parts) - child.level + 1])
                    base = f"{parent}.{base}" if base else parent
                found.add(base)
                found.update(f"{base}.{a.name}" for a in child.names)  # a submodule, if it is one
            visit(child)

    visit(tree)
    return found


@functools.cache
def _closure(module: str, skip: tuple[str, ...] = ()) -> frozenset[tuple[str, Path]]:
    """``module`` and every module it imports, transitively, of this suite, of ``module``'s own
    top-level package (a user's plugin package, installed or not) or of a user's folder, less
    the modules that compute no number (:func:`numeric`)."""
    hashed = PROJECT_PACKAGES | {module.split(".")[0]}
    seen: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen or not numeric(name, skip):
            continue
        path = _module_file(name, hashed)
        if path is None:
            continue
        seen[name] = path
        todo.extend(n for n in _imports(path, name) if n not in seen)
        parent = name.rpartition(".")[0]
        if parent:
            todo.append(parent)  # a package's __init__ runs on import
    return frozenset(seen.items())


@functools.cache
def _file_digest(path: Path) -> str:
    """The hash of a file's code: its syntax tree without docstrings and messages
    (:func:`_without_messages`), so that editing a comment, a docstring, a message or the layout
    changes no identity, while any change of what computes does."""
    text, digest = _source(path)
    return _cached(f"code:{_KEY}:{digest}", lambda: _code_digest(text, path))


def _code_digest(text: str, path: Path) -> str:
    tree = ast.parse(text, filename=str(path))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
        _without_messages(node)
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


# Calls whose arguments are text for a person, never a number of a run.
_MESSAGE_CALLS = frozenset({"print", "warn", "warnings.warn"})


def _without_messages(node: ast.AST) -> None:
    """Drop a node's message in place: the arguments of the exception a ``raise`` makes (its
    type stays), an ``assert``'s message, and the arguments of ``print`` and ``warnings.warn``."""
    if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
        node.exc.args, node.exc.keywords = [], []
    elif isinstance(node, ast.Assert):
        node.msg = None
    elif isinstance(node, ast.Call) and ast.unparse(node.func) in _MESSAGE_CALLS:
        node.args, node.keywords = [], []


def source_hash(modules: Iterable[str], skip: Iterable[str] = ()) -> str:
    """A hash of the source files of ``modules`` and everything of the suite's or the user's
    they import (file contents, by module name: moving a checkout changes nothing), less the
    modules (and packages) in ``skip``. Once per process and list of modules, as each file's
    digest is (a run's id needs it several times)."""
    return _source_hash(tuple(modules), tuple(skip))


@functools.cache
def _source_hash(modules: tuple[str, ...], skip: tuple[str, ...] = ()) -> str:
    files: dict[str, str] = {}
    for module in modules:
        for name, path in _closure(module, skip):
            files[name] = _file_digest(path)
    _write_cache()
    return hashlib.sha256(json.dumps(sorted(files.items())).encode()).hexdigest()[:16]


def class_modules(cls: type) -> list[str]:
    """The modules that define a class and its bases (the base classes hold shared code)."""
    return [c.__module__ for c in cls.__mro__ if c.__module__ not in ("builtins", "abc")]


def system_source(system: Any) -> str:
    """What a system's simulated trajectories depend on besides its parameters: its code, the
    simulation's, and the numeric libraries' versions."""
    return f"{source_hash([*class_modules(type(system)), 'bench.data.simulate'])}:{_hash(library_versions(), 8)}"


def stable_hash(obj: Any, digits: int) -> str:
    """``digits`` hex digits of the SHA-256 of ``obj`` as sorted JSON."""
    return _hash(obj, digits)


def _hash(obj: Any, digits: int) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:digits]


def certificate_key(weights: list, points: Any, seed: int, multipliers: list | None = None,
                    settings: dict | None = None) -> str:
    """A certificate's cache key: the weights' bytes, the lower bound's points and seed, the
    network's structural LipSDP multipliers (if any), the ``lipschitz.*`` settings, and the
    certificate code's source."""
    h = hashlib.sha256()
    h.update(repr(sorted((settings or {}).items())).encode())
    for lam in multipliers or []:
        h.update(b"T" + lam.tobytes())
    for W, b in weights:
        h.update(W.tobytes())
        h.update(repr(W.shape).encode())
        h.update(b.tobytes())
    if points is not None:
        h.update(points.tobytes())
    h.update(f"{seed}:{source_hash(CERTIFICATE_MODULES)}:{sorted(library_versions().items())}".encode())
    return h.hexdigest()[:24]
