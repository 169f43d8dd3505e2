"""A sweep's spec (YAML) read into a plan: every run with its config, scenario, draw, seed.

    name: lesson-fleet
    draws: 2000                      # motors drawn from the population
    seed: 1                          # of the draws (the motors and each run's noise seed)
    configs: [../drive.yaml]         # the single-axis drive configs under test
    scenarios: [../scenarios/lesson.yaml]  # templates: reference, noise, delays, faults
    grid:                            # every combination, each against every motor
      config.estimator.kind: [rls, normalized_gradient]
    population:                      # per draw; ``*``: every item of a list
      inertia: {key: scenario.plant.segments.*.inertia, scale: {uniform: [0.8, 1.2]}}
      delay: {key: scenario.plant.input_delay_samples, value: {choice: [0, 1]}}
    correlations: [{between: [inertia, load], rho: 0.5}]
    merit: rms_tracking_error        # the figure the summary ranks by (larger is worse)
    worst: 5                         # the worst runs the summary lists

Keys start with ``config.`` or ``scenario.``; distributions are ``{uniform: [lo, hi]}``,
``{normal: {mean: m, std: s, clip: [lo, hi]}}`` (clip optional) or ``{choice: [...]}``.
Every config and template meets every grid combination and every draw; draw k is the
same motor and the same noise seed for all of them (paired comparisons).  Reading the
spec builds one run of each (config, combination, template) and checks its key paths,
so a bad spec is one line naming its key before anything runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drivectl import __version__
from drivectl.config import read_yaml
from drivectl.config.overrides import KeyPathError, scale_key, set_key
from drivectl.config.schema import Node
from drivectl.errors import ConfigError, DrivectlError
from drivectl.sweep.population import (
    Choice,
    Distribution,
    Normal,
    Uniform,
    correlation_matrix,
    draw,
    is_positive_definite,
)

MERITS = ("rms_tracking_error", "max_abs_tracking_error", "rms_prediction_error")
TARGETS = ("config", "scenario")
DEFAULT_WORST = 5


@dataclass(frozen=True)
class Change:
    """A key a draw sets (``scale``: multiplies what the document has there)."""

    column: str
    target: str  # "config" | "scenario"
    path: str
    scale: bool


@dataclass(frozen=True)
class Variant:
    """A config under test: one file with one combination of the grid."""

    index: int
    config_path: str
    config: Any  # the document with the grid's config keys set
    scenario_sets: tuple[tuple[str, Any], ...]  # the grid's scenario keys
    grid: tuple[tuple[str, Any], ...]  # (grid key, value), for the table and the command
    label: str


@dataclass(frozen=True)
class Template:
    index: int
    path: str
    document: Any


@dataclass(frozen=True)
class RunTask:
    run_id: str
    variant: Variant
    template: Template
    draw: int
    seed: int
    values: tuple[Any, ...]  # one per change, in the spec's order
    changes: tuple[Change, ...]

    def documents(self) -> tuple[Any, Any]:
        """(config, scenario) documents of this run: the variant's, the draw's keys set."""
        config, scenario = self.variant.config, self.template.document
        for path, value in self.variant.scenario_sets:
            scenario = set_key(scenario, path, value)
        for change, value in zip(self.changes, self.values, strict=True):
            edit = scale_key if change.scale else set_key
            if change.target == "config":
                config = edit(config, change.path, value)
            else:
                scenario = edit(scenario, change.path, value)
        return config, set_key(scenario, "seed", self.seed)


@dataclass(frozen=True)
class SweepSpec:
    source: str
    name: str
    draws: int
    seed: int
    variants: tuple[Variant, ...]
    templates: tuple[Template, ...]
    changes: tuple[Change, ...]
    distributions: tuple[Distribution, ...]
    correlation: np.ndarray
    merit: str
    worst: int
    fingerprint: str  # of the spec and every file it names: a rerun must match it

    @property
    def grid_keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.variants[0].grid) if self.variants else ()

    @property
    def runs(self) -> int:
        return len(self.variants) * len(self.templates) * self.draws

    def tasks(self) -> list[RunTask]:
        """Every run, in run-id order (the documents are shared, not copied)."""
        params, seeds = np.random.SeedSequence(self.seed).spawn(2)
        rng = np.random.default_rng(params)
        drawn = draw(self.distributions, self.correlation, self.draws, rng)
        noise = np.random.default_rng(seeds).integers(0, 2**31 - 1, size=self.draws)
        width = [len(str(max(n - 1, 0))) for n in (len(self.variants), len(self.templates))]
        width.append(len(str(max(self.draws - 1, 0))))
        return [
            RunTask(
                f"v{v.index:0{width[0]}d}-s{t.index:0{width[1]}d}-d{k:0{width[2]}d}",
                v,
                t,
                k,
                int(noise[k]),
                drawn[k],
                self.changes,
            )
            for v in self.variants
            for t in self.templates
            for k in range(self.draws)
        ]


def load_spec(path: str | Path) -> SweepSpec:
    root = read_yaml(path)
    root.keys(
        required=("name", "draws", "configs", "scenarios"),
        optional=("seed", "grid", "population", "correlations", "merit", "worst"),
    )
    base = Path(path).resolve().parent
    configs = [_document(item, base) for item in root["configs"].items(min_length=1)]
    templates = tuple(
        Template(i, doc_path, doc)
        for i, (doc_path, doc) in enumerate(
            _document(item, base) for item in root["scenarios"].items(min_length=1)
        )
    )
    grid = _grid(root["grid"]) if "grid" in root else ()
    changes, distributions = _population(root["population"]) if "population" in root else ((), ())
    names = [c.column for c in changes]
    pairs = _correlations(root["correlations"], names) if "correlations" in root else []
    correlation = correlation_matrix(names, pairs)
    if not is_positive_definite(correlation):
        raise root["correlations"].fail("correlations jointly possible (positive definite)")
    variants: list[Variant] = []
    for (config_path, config), combo in itertools.product(
        configs, itertools.product(*(values for _, _, values in grid))
    ):
        sets, config_doc = [], config
        for (key, node, _), value in zip(grid, combo, strict=True):
            target, sub = _split(key, node)
            if target == "config":
                config_doc = _edit(node, config_doc, sub, value, set_key)
            else:
                sets.append((sub, value))
        chosen = tuple((key, value) for (key, _, _), value in zip(grid, combo, strict=True))
        label = " ".join([Path(config_path).name, *(f"{k}={v}" for k, v in chosen)])
        variants.append(Variant(len(variants), config_path, config_doc, tuple(sets), chosen, label))
    spec = SweepSpec(
        source=root.source,
        name=root["name"].string(),
        draws=root["draws"].integer(ge=1),
        seed=root["seed"].integer(ge=0) if "seed" in root else 0,
        variants=tuple(variants),
        templates=templates,
        changes=changes,
        distributions=distributions,
        correlation=correlation,
        merit=root["merit"].choice(MERITS) if "merit" in root else MERITS[0],
        worst=root["worst"].integer(ge=0) if "worst" in root else DEFAULT_WORST,
        fingerprint=_fingerprint(root.value, configs, templates),
    )
    _check_runs(spec, root)
    return spec


def _document(item: Node, base: Path) -> tuple[str, Any]:
    """A file the spec names (relative to the spec), read as a document."""
    path = (base / item.string()).resolve()
    try:
        doc = read_yaml(path)
    except ConfigError as exc:
        raise item.fail("a readable YAML file", f"{item.value!r} ({exc})") from None
    if not isinstance(doc.value, dict):
        raise item.fail("a config or scenario file (a mapping)", f"{item.value!r}")
    if "axes" in doc.value:
        raise item.fail("a single-axis file (a sweep runs one axis)", f"{item.value!r} has axes:")
    return str(path), doc.value


def _split(key: str, node: Node) -> tuple[str, str]:
    target, _, sub = key.partition(".")
    if target not in TARGETS or not sub:
        raise node.fail("a key starting config. or scenario.", repr(key))
    return target, sub


def _grid(node: Node) -> tuple[tuple[str, Node, list[Any]], ...]:
    if not isinstance(node.value, dict) or not node.value:
        raise node.fail("a mapping of keys to lists of values")
    out = []
    for key in node.value:
        child = node[key]
        _split(str(key), child)
        out.append((str(key), child, [v.value for v in child.items(min_length=1)]))
    return tuple(out)


def _population(node: Node) -> tuple[tuple[Change, ...], tuple[Distribution, ...]]:
    if not isinstance(node.value, dict) or not node.value:
        raise node.fail("a mapping of names to {key, scale or value}")
    changes, dists = [], []
    for name in node.value:
        item = node[name]
        item.keys(required=("key",), optional=("scale", "value"))
        if ("scale" in item) == ("value" in item):
            raise item.fail("exactly one of scale, value", "both" if "scale" in item else "neither")
        target, sub = _split(item["key"].string(), item["key"])
        op = "scale" if "scale" in item else "value"
        dist = _distribution(item[op])
        if op == "scale" and isinstance(dist, Choice):
            for k, v in enumerate(dist.values):
                Node(item.source, item[op].child_path("choice") + f"[{k}]", v).number()
        changes.append(Change(str(name), target, sub, op == "scale"))
        dists.append(dist)
    return tuple(changes), tuple(dists)


def _distribution(node: Node) -> Distribution:
    node.keys(required=(), optional=("uniform", "normal", "choice"))
    if len(node.value) != 1:
        raise node.fail("one of uniform, normal, choice", f"{len(node.value)} of them")
    if "uniform" in node:
        return Uniform(*node["uniform"].interval())
    if "choice" in node:
        return Choice(tuple(v.value for v in node["choice"].items(min_length=1)))
    n = node["normal"]
    n.keys(required=("mean", "std"), optional=("clip",))
    low, high = n["clip"].interval() if "clip" in n else (-np.inf, np.inf)
    return Normal(n["mean"].number(), n["std"].number(gt=0.0), float(low), float(high))


def _correlations(node: Node, names: list[str]) -> list[tuple[str, str, float]]:
    out = []
    for item in node.items():
        item.keys(required=("between", "rho"))
        pair = item["between"].items()
        if len(pair) != 2:
            raise item["between"].fail("two population names")
        first, second = (p.choice(names) for p in pair)
        if first == second:
            raise item["between"].fail("two different names", f"{first} twice")
        rho = item["rho"].number(gt=-1.0, lt=1.0)
        out.append((first, second, rho))
    return out


def _edit(node: Node, doc: Any, path: str, value: Any, edit: Any) -> Any:
    try:
        return edit(doc, path, value)
    except KeyPathError as exc:
        raise node.fail("a key path into the document", str(exc)) from None


def _check_runs(spec: SweepSpec, root: Node) -> None:
    """One run of each (variant, template), the population at its middle: key paths that
    lead nowhere are named by their spec key; the rest of what the run would refuse (a
    value out of range, a sample_time mismatch) is the config loader's line."""
    from drivectl.sweep.worker import build

    middle = tuple(d.quantile(0.0) for d in spec.distributions)
    population = root["population"] if spec.changes else None
    for variant in spec.variants:
        for template in spec.templates:
            task = RunTask("check", variant, template, 0, spec.seed, middle, spec.changes)
            for i, change in enumerate(spec.changes):
                doc = variant.config if change.target == "config" else template.document
                edit = scale_key if change.scale else set_key
                assert population is not None
                _edit(population[change.column]["key"], doc, change.path, middle[i], edit)
            try:
                build(task)
            except DrivectlError as exc:
                raise ConfigError(
                    spec.source, "", f"runs the simulator takes ({variant.label})", str(exc)
                ) from None


def _fingerprint(spec: Any, configs: list[tuple[str, Any]], templates: Any) -> str:
    files = [doc for _, doc in configs] + [t.document for t in templates]
    text = json.dumps([__version__, spec, files], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
