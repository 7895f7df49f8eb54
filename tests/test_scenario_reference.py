"""docs/scenario-reference.md is up to date, names exactly the fields the loader accepts, and
its defaults are the code's (scripts/gen_scenario_reference.py generates it)."""

from __future__ import annotations

import importlib.util
import inspect
import math
import re
import sys
import tomllib
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import pytest

from quadtrack.cli.batch import BATCH_KEYS, batch_definition
from quadtrack.cli.sweep import SWEEP_KEYS, sweep_definition, sweep_spec
from quadtrack.config import (
    REFERENCES,
    TOP_LEVEL,
    merge_scenarios,
    packaged_scenario,
    read_scenario_dict,
    scenario_from_dict,
)
from quadtrack.controllers import CONTROLLERS
from quadtrack.model.aerodynamics import AeroParams
from quadtrack.model.disturbances import Disturbance, DisturbanceProfile
from quadtrack.model.motors import MotorModel
from quadtrack.model.sensors import SensorModel
from quadtrack.model.vehicle import VehicleParams
from quadtrack.model.wind import DrydenParams, WindGust, WindModel, WindSinusoid
from quadtrack.simulation import InitialState, Scenario, nominal_belief
from quadtrack.validation import ConfigError

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scenario-reference.md"
GENERATOR = ROOT / "scripts" / "gen_scenario_reference.py"
UNDOCUMENTED = "not_a_documented_field"
REGISTRIES = {"controller": CONTROLLERS, "reference": REFERENCES}
#: The dataclass behind each model table and sub-table (its declared defaults are the code's).
MODELS = {"motors": MotorModel, "aero": AeroParams, "wind": WindModel,
          "wind.sinusoid": WindSinusoid, "wind.gust": WindGust, "wind.dryden": DrydenParams,
          "disturbance": Disturbance, "disturbance.force": DisturbanceProfile,
          "disturbance.torque": DisturbanceProfile, "sensors": SensorModel}


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_scenario_reference", GENERATOR)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while the class is made
    spec.loader.exec_module(mod)
    return mod


gen = _load_generator()


# --- the document as data ------------------------------------------------------------------
@dataclass
class DocTable:
    """A field table of the doc: its TOML table (path), controller/reference type, rows."""

    path: str
    type: str | None
    rows: dict[str, dict[str, str]] = field(default_factory=dict)


def _cells(line: str) -> list[str]:
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def parse_doc(text: str) -> tuple[list[DocTable], list[tuple[str, str | None]], list[str]]:
    """(field tables, every (path, type) heading, ```toml blocks)."""
    tables: list[DocTable] = []
    headings: list[tuple[str, str | None]] = []
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    path, typ, current, columns = "", None, None, []
    for line in text.splitlines():
        if line.startswith("#"):
            m = re.search(r"`\[([\w.]+)\]`", line)
            t = re.search(r'`type = "(\w+)"`', line)
            path, typ, current = (m.group(1) if m else ""), (t.group(1) if t else None), None
            headings.append((path, typ))
        elif line.startswith("|"):
            cells = _cells(line)
            if current is None:
                columns, current = cells, DocTable(path, typ)
                tables.append(current)
            elif not set(line) <= set("|-"):
                row = dict(zip(columns, cells, strict=True))
                current.rows[row["field"].strip("`")] = row
        else:
            current = None
    return tables, headings, blocks


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def parsed(doc):
    return parse_doc(doc)


@pytest.fixture(scope="module")
def tables(parsed) -> list[DocTable]:
    return parsed[0]


def literal(cell: str) -> Any:
    """The documented default as a Python value, or MISSING for a note (*required*, …)."""
    if cell.startswith("`") and cell.endswith("`"):
        return tomllib.loads(f"v = {cell[1:-1]}")["v"]
    return MISSING


def sample(row: dict[str, str], vehicle: dict[str, Any]) -> Any:
    """A valid value for a field without a literal default, from its type (or the vehicle)."""
    v = literal(row["default"])
    if v is not MISSING:
        return v
    if "[vehicle]" in row["default"] and vehicle[row["field"].strip("`")] is not None:
        return vehicle[row["field"].strip("`")]
    t = row["type"]
    if t.startswith("one of"):
        return re.findall(r'`"([^"]*)"`', t)[0]
    if m := re.match(r"array of (\d+) floats", t):
        return [0.0] * int(m.group(1))
    return {"float": 1.0, "string": "x", "boolean": False, "integer": 1}[t]


def snippet(table: DocTable, values: dict[str, Any]) -> dict:
    """A scenario dict setting ``values`` in ``table`` (with its type)."""
    parts = table.path.split(".") if table.path else []
    node: dict = dict(values)
    for p in reversed(parts):
        node = {p: node}
    if table.type:
        node[parts[0]] = {"type": table.type, **node[parts[0]]}
    return node


def _examples() -> list[dict]:
    """Every packaged scenario (scenarios/**/*.toml, the conditions too) and every TOML
    example of the doc, as dicts."""
    folder = packaged_scenario("paper").parent
    out = [read_scenario_dict(p) for p in sorted(folder.rglob("*.toml"))]
    return out + [tomllib.loads(b) for b in parse_doc(DOC.read_text(encoding="utf-8"))[2]]


EXAMPLES = _examples()


def _at(d: dict, path: str) -> dict | None:
    node: Any = d
    for part in path.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def required_values(table: DocTable, key: str | None = None) -> dict[str, Any]:
    """Values that make a table valid: its *required* fields, from a packaged scenario or a
    doc example using its type. With ``key``, from an example that gives ``key`` if there is
    one (a table read in two forms, [wind.dryden]: the example shows the form of ``key``),
    with the example's subtables (the gains its options need: [controller.gains])."""
    need = [k for k, r in table.rows.items() if r["default"] == "*required*"]
    found, subtables = [], []
    for d in EXAMPLES:
        t = _at(d, table.path)
        top = d.get(table.path.split(".")[0], {})
        if t is not None and top.get("type") == table.type and all(k in t for k in need):
            found.append({k: v for k, v in t.items() if k in table.rows})
            subtables.append({k: v for k, v in t.items() if isinstance(v, dict)})
    with_key = [{**t, **sub} for t, sub in zip(found, subtables, strict=True) if key in t]
    if with_key:
        return with_key[0]
    forms = any(r["default"].startswith("*required (") for r in table.rows.values())
    if found:  # all of one form, else the required fields only
        return found[0] if forms else {k: found[0][k] for k in need}
    if not need:
        return {}
    pytest.fail(f"[{table.path}] type {table.type}: no packaged scenario or doc example gives "
                f"{need}")


def loader_allowed(path: tuple[str, ...], typ: str | None = None,
                   inner: dict | None = None) -> set[str]:
    """What the loader accepts in a table, from the error naming an unknown field; ``inner``
    (one key) is given in the table too, a key that may select another form of it (none if
    the loader rejects it alone)."""
    node: dict = {**(inner or {}), UNDOCUMENTED: 0}
    for p in reversed(path):
        node = {p: node}
    if typ:
        node[path[0]] = {"type": typ, **node[path[0]]}
    with pytest.raises(ConfigError, match="unknown field") as exc:
        scenario_from_dict(node)
    if inner and f"{'.'.join((*path, *inner))}'" in str(exc.value):
        return set()  # the inner key selects no form on its own: it is the unknown one
    assert f"{'.'.join((*path, UNDOCUMENTED))}'" in str(exc.value)
    return {k.strip() for k in str(exc.value).split("allowed:")[1].split(",")}


def batch_check(tmp_path: Path, table: dict) -> tuple[dict, dict]:
    f = tmp_path / "batch.toml"
    f.write_text("[batch]\n" + "".join(f"{k} = {gen.toml_literal(v)}\n" for k, v in table.items()),
                 encoding="utf-8")
    return batch_definition(f, None, None, (), None)


def sweep_check(tmp_path: Path, table: dict) -> dict:
    """sweep_spec of a file whose [sweep] table is ``table`` (values as TOML literals)."""
    f = tmp_path / "sweep.toml"
    f.write_text("[sweep]\n" + "".join(f"{k} = {gen.toml_literal(v)}\n" for k, v in table.items()),
                 encoding="utf-8")
    return sweep_spec(f)


#: A value for each [sweep] key that makes a valid study (with the keys it needs besides).
SWEEP_SAMPLES = {"grid": ({"vehicle.mass": "linspace(0.6,0.9,3)"}, {}),
                 "vary": ({"vehicle.mass": "norm(0.74,0.05)"}, {"samples": 4}),
                 "samples": (4, {"vary": {"vehicle.mass": "uniform(0.6,0.9)"}}),
                 "sobol": (8, {"vary": {"vehicle.mass": "uniform(0.6,0.9)"}}),
                 "lhs": (5, {"vary": {"vehicle.mass": "uniform(0.6,0.9)"}}),
                 "seed": (3, {}), "seeds": (2, {}), "controllers": ([{"label": "pid"}], {}),
                 "chunk": (16, {}), "metric": ("settling_time", {})}


def canon(sc: Scenario) -> dict:
    """A scenario as comparable data (references compare by their parameters)."""
    d = {f.name: getattr(sc, f.name) for f in fields(sc) if f.name != "reference"}
    return {**d, "reference": (type(sc.reference), sc.reference.describe())}


def _norm(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_norm(x) for x in v]
    return v


# --- (1) up to date -------------------------------------------------------------------------
def test_committed_reference_is_up_to_date(doc):
    assert doc == gen.generate(), ("docs/scenario-reference.md is out of date: run "
                                   "python scripts/gen_scenario_reference.py")


def test_check_mode_exit_codes(tmp_path):
    out = tmp_path / "ref.md"
    out.write_text("stale\n", encoding="utf-8")
    assert gen.main(["--check", "--out", str(out)]) == 1
    assert gen.main(["--out", str(out)]) == 0
    assert gen.main(["--check", "--out", str(out)]) == 0


def test_a_section_unknown_to_the_generator_fails_loudly(monkeypatch):
    new = "zz_not_a_section"
    assert new not in TOP_LEVEL
    monkeypatch.setattr(gen.config, "TOP_LEVEL", (*TOP_LEVEL, new))
    with pytest.raises(gen.GeneratorError, match=new):
        gen.build()


# --- (2) every documented field is accepted, an undocumented one is not ---------------------
def test_every_documented_field_is_accepted(tables, tmp_path):
    base = read_scenario_dict("paper")
    vehicle = {f.name: getattr(VehicleParams(), f.name) for f in fields(VehicleParams)}
    checked = 0
    for t in tables:
        if t.path == "sweep":
            given = {k: literal(r["default"]) for k, r in t.rows.items()}
            spec = sweep_check(tmp_path, {k: v for k, v in given.items() if v is not MISSING})
            assert set(spec) == set(t.rows) == set(SWEEP_SAMPLES)
            for key, (value, besides) in SWEEP_SAMPLES.items():
                got = sweep_check(tmp_path, {key: value, **besides})[key]
                assert got is not None and got != spec[key], key
            with pytest.raises(ConfigError, match="unknown field"):
                sweep_check(tmp_path, {UNDOCUMENTED: 1})
            continue
        if t.path == "batch":
            given = {k: literal(r["default"]) for k, r in t.rows.items()}
            spec = batch_check(tmp_path, {k: 1 if v is MISSING else v
                                          for k, v in given.items()})[1]
            assert set(spec) == set(t.rows)
            with pytest.raises(ConfigError, match="unknown field"):
                batch_check(tmp_path, {"samples": 1, UNDOCUMENTED: 1})
            continue
        for key, row in t.rows.items():
            if t.path == "" and key == "extends":
                f = tmp_path / "child.toml"
                f.write_text('extends = "paper"\n', encoding="utf-8")
                scenario_from_dict(read_scenario_dict(f))
                continue
            req = required_values(t, key)
            value = (req[key] if key in req and literal(row["default"]) is MISSING
                     else sample(row, vehicle))
            d = merge_scenarios(base, snippet(t, {**req, key: value}))
            try:
                scenario_from_dict(d)
            except ConfigError as exc:
                pytest.fail(f"[{t.path}] {t.type or ''} {key} = {value!r}: {exc}")
            checked += 1
        req = required_values(t)
        with pytest.raises(ConfigError, match="unknown field"):
            scenario_from_dict(merge_scenarios(base, snippet(t, {**req, UNDOCUMENTED: 1})))
    assert checked > 100


# --- (3) every field the loader accepts is documented ---------------------------------------
def test_every_accepted_field_is_documented(tables, parsed):
    headings = parsed[1]
    by = {(t.path, t.type): set(t.rows) for t in tables}
    rows = {(t.path, t.type): t.rows for t in tables}
    top = by[("", None)] | {p for p, _ in headings if p and "." not in p}
    assert top == set(TOP_LEVEL) == loader_allowed(())
    for path, registry in REGISTRIES.items():
        assert set(rows[(path, None)]) == {"type"}
        doc_types = re.findall(r'`"(\w+)"`', rows[(path, None)]["type"]["type"])
        assert doc_types == list(registry)
        for typ in registry:
            assert (path, typ) in headings, f"no section for [{path}] type = {typ!r}"
            subs = {p.split(".", 1)[1] for p, t in headings if p.startswith(f"{path}.")
                    and t == typ}
            documented = by.get((path, typ), set()) | subs
            assert documented == loader_allowed((path,), typ) - {"type"}, (path, typ)
            for sub in subs:
                assert by[(f"{path}.{sub}", typ)] == loader_allowed((path, sub), typ)
    plain = {p for p, t in headings if t is None and p and p not in REGISTRIES and "." not in p}
    assert plain == set(TOP_LEVEL) - by[("", None)] - set(REGISTRIES)
    for path in plain - {"batch", "sweep"}:
        subs = {p.split(".", 1)[1] for p, t in headings if p.startswith(f"{path}.")}
        assert by.get((path, None), set()) | subs == _allowed_in_any_form((path,), by), path
        for sub in subs:
            full = f"{path}.{sub}"
            assert by[(full, None)] == _allowed_in_any_form((path, sub), by), full
    assert list(rows[("batch", None)]) == list(BATCH_KEYS)
    assert list(rows[("sweep", None)]) == list(SWEEP_KEYS)


def _allowed_in_any_form(path: tuple[str, ...], by: dict) -> set[str]:
    """What the loader accepts in a table, alone or next to any documented field of it (a
    field that selects another form, [wind.dryden] severity, makes the loader accept others)."""
    allowed = loader_allowed(path)
    for key in by.get((".".join(path), None), ()):
        allowed |= loader_allowed(path, inner={key: 0})
    return allowed


# --- (4) documented defaults are the code's defaults ----------------------------------------
def _field_default(cls: type, name: str) -> Any:
    """The declared default of a dataclass field (inspect.Parameter.empty: none)."""
    f = next(f for f in fields(cls) if f.name == name)
    if f.default is not MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not MISSING else inspect.Parameter.empty


def code_default(t: DocTable, key: str, tmp_path: Path) -> Any:
    """The default of a field as the dataclasses and signatures declare it."""
    if t.path in ("vehicle", "belief"):
        v = _field_default(VehicleParams, key)
        return nominal_belief(VehicleParams(**{key: v})).__dict__[key] if t.path == "belief" else v
    if t.path == "plant":
        return _field_default(Scenario, {"model": "plant_model"}[key])
    if t.path == "initial":
        return _field_default(InitialState, key)
    if t.path == "simulation":
        return _field_default(Scenario, key)
    if t.path in REGISTRIES and t.type is None:
        assert key == "type"
        attr = _field_default(Scenario, t.path)
        return next(k for k, c in REGISTRIES[t.path].items() if type(attr) is c)
    if t.path == "controller":
        ctrl = CONTROLLERS[t.type]()
        holders = [ctrl, *(getattr(ctrl, f.name) for f in fields(ctrl)
                           if is_dataclass(getattr(ctrl, f.name)))]
        return next(getattr(h, key) for h in holders if key in [f.name for f in fields(h)])
    if t.path == "controller.gains":
        return getattr(CONTROLLERS[t.type]().gains, key)
    if t.path == "reference":
        return inspect.signature(REFERENCES[t.type]).parameters[key].default
    if t.path == "batch":
        return batch_check(tmp_path, {"samples": 1})[1][key]
    if t.path == "sweep":
        return sweep_check(tmp_path, {})[key]
    if t.path in MODELS:
        return _field_default(MODELS[t.path], key)
    raise AssertionError(f"no code default known for [{t.path}] (extend code_default)")


def test_documented_defaults_are_the_dataclass_defaults(tables, tmp_path):
    n = 0
    for t in tables:
        for key, row in t.rows.items():
            documented = literal(row["default"])
            if documented is MISSING:
                continue
            expected = code_default(t, key, tmp_path)
            if isinstance(expected, float) and math.isnan(expected):
                assert math.isnan(documented)
            else:
                assert _norm(documented) == _norm(expected), (t.path, t.type, key)
            n += 1
    assert n > 100


def test_setting_a_documented_default_changes_nothing(tables):
    """The loader's view of "default": giving the documented value builds the same scenario as
    leaving the field out."""
    for t in tables:
        if t.path in ("", "batch", "sweep"):
            continue
        req = required_values(t)
        without = canon(scenario_from_dict(snippet(t, req)))
        for key, row in t.rows.items():
            documented = literal(row["default"])
            if documented is MISSING or key in req:
                continue
            got = canon(scenario_from_dict(snippet(t, {**req, key: documented})))
            assert got == without, (t.path, t.type, key)


def test_notes_instead_of_defaults_mean_what_they_say(tables, tmp_path):
    """*unset* fields are None in the code, *required* ones have no default."""
    for t in tables:
        for key, row in t.rows.items():
            if row["default"] == "*unset*":
                assert code_default(t, key, tmp_path) is None, (t.path, key)
            elif row["default"] == "*required*" and t.path != "batch":
                assert code_default(t, key, tmp_path) is inspect.Parameter.empty, (t.path, key)
            elif row["default"].startswith("*required (") and t.path in MODELS \
                    and f"{t.path}.{key}" not in gen.LOADER_ONLY:  # one form of a table
                assert code_default(t, key, tmp_path) is inspect.Parameter.empty, (t.path, key)


def test_documented_presets_are_the_code_presets(doc):
    """`preset = "X"` (…) sets `a = v`, …: the loader builds exactly that (the rest default)."""
    found = re.findall(r'^`preset = "(\w+)"` \(`[\w.]+\(\)`\) sets (.*?); the other fields of '
                       r'`\[(\w+)\]`', doc, re.M)
    assert {(path, name) for name, _, path in found} == {("aero", "typical"),
                                                          ("sensors", "motion_capture")}
    for name, sets, path in found:
        given = tomllib.loads("\n".join(re.findall(r"`([^`]+)`", sets)))
        model = getattr(scenario_from_dict({path: {"preset": name}}), path)
        for f in fields(MODELS[path]):
            expected = given.get(f.name, _field_default(MODELS[path], f.name))
            assert _norm(getattr(model, f.name)) == _norm(expected), (path, name, f.name)


# --- examples --------------------------------------------------------------------------------
def test_toml_examples_in_the_doc_load(parsed, tmp_path):
    blocks = parsed[2]
    assert blocks
    for i, text in enumerate(blocks):
        f = tmp_path / f"example{i}.toml"
        f.write_text(text, encoding="utf-8")
        scenario_from_dict(read_scenario_dict(f))
        if "[batch]" in text:
            batch_definition(f, None, None, (), None)
        if "[sweep]" in text:
            sweep_definition(f)
