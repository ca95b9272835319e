"""The experiment schema: loading, problems (one line each, with path, value, reason and line),
``--set`` overrides, resolution round trip and the Markdown reference."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from nfexp.prepare import resolve
from nfexp.config import ConfigError, Experiment, dump_yaml, load_experiment, schema_markdown

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = sorted((ROOT / "experiments").glob("*.yaml"))
HEADLINE = ROOT / "experiments" / "headline.yaml"


def problems(text: str | None = None, sets: list[str] | None = None, path=None) -> list[str]:
    """The problem lines of a bad experiment (fails the test if it loads)."""
    with pytest.raises(ConfigError) as ei:
        load_experiment(path, sets=sets, text=text)
    lines = str(ei.value).split("\n")
    assert len(lines) == len(ei.value.problems)
    return lines


# ----------------------------------------------------------------------------- bad files

LUMPED_NOT_PD = "plant: {a1: 1.0, a2: 2.0, a3: 1.0, a4: 0.1, a5: 0.1, a6: 5.0, a7: 1.0}\n"

BAD = [
    # (id, yaml text, path, value as shown, reason fragment, line)
    ("unknown-key", "name: x\ncontroller:\n  gains:\n    K_X: 3\n",
     "controller.gains.K_X", "3", "unknown key", 4),
    ("unknown-section", "name: x\nplnt: {m1: 1}\n", "plnt", "{m1: 1}", "unknown key", 2),
    ("wrong-type", "name: x\ncontroller:\n  gains:\n    K_F: fast\n",
     "controller.gains.K_F", "'fast'", "number", 4),
    ("wrong-type-in-list", "controller:\n  gains:\n    K_D: [1, abc]\n",
     "controller.gains.K_D[1]", "'abc'", "number", 3),
    ("wrong-type-section", "name: x\nplant: 3\n", "plant", "3", "dictionary", 2),
    ("list-too-long", "controller:\n  gains:\n    K_D: [1, 2, 3]\n",
     "controller.gains.K_D", "[1, 2, 3]", "at most 2", 3),
    ("out-of-range", "name: x\ncontroller:\n  gains:\n    K_F: -1\n",
     "controller.gains.K_F", "-1", "greater than or equal to 0", 4),
    ("out-of-range-list", "controller:\n  gains:\n    K_D: [1, -2]\n",
     "controller.gains.K_D", "[1.0, -2.0]", ">= 0", 3),
    ("out-of-range-int", "name: x\nseed: -3\n", "seed", "-3", "greater than or equal to 0", 2),
    ("bad-literal", "constraint:\n  elbow: sideways\n", "constraint.elbow", "'sideways'", "'down'", 2),
    ("unreachable-radius-high", "name: x\nconstraint: {radius: 0.9}\n",
     "constraint.radius", "0.9", "unreachable", 2),
    ("unreachable-radius-low", "plant: {l1: 0.4, l2: 0.3}\nconstraint:\n  radius: 0.05\n",
     "constraint.radius", "0.05", "|l1 - l2| < R < l1 + l2", 3),
    ("unreachable-radius-equal", "plant: {l1: 0.4, l2: 0.3}\nconstraint:\n  radius: 0.7\n",
     "constraint.radius", "0.7", "unreachable", 3),
    ("mass-not-pd", LUMPED_NOT_PD, "plant", "a2=2.0", "positive definite", 1),
    ("mass-singular-physical", "plant: {lc2: 0, I2: 0}\n", "plant", "a3=0.0", "not positive definite", 1),
    ("believed-mass-singular", "controller:\n  model: {lc2: 0, I2: 0}\n", "controller.model", "a3=0.0",
     "believed mass matrix is not positive definite", 2),
    ("lumped-partial", "plant: {a1: 1.0}\n", "plant", "a2", "give all of a1..a7", 1),
    ("lumped-negative-friction",
     "plant: {a1: 0.2, a2: 0.05, a3: 0.02, a4: -0.1, a5: 0.1, a6: 5.0, a7: 1.0}\n",
     "plant.a4", "-0.1", ">= 0", 1),
    ("disturbance-unknown-type", "name: x\ndisturbances:\n  - type: kick\n    t: 1\n",
     "disturbances[0].type", "'kick'", "torque_step", 3),
    ("disturbance-no-type", "disturbances:\n  - {joint: 1, amplitude: 2}\n",
     "disturbances[0].type", "", "required", 2),
    ("disturbance-field", "disturbances:\n  - type: torque_step\n    joint: 3\n    amplitude: 1\n",
     "disturbances[0].joint", "3", "1 or 2", 3),
    ("disturbance-window", "disturbances:\n  - {type: torque_step, joint: 1, amplitude: 1, t_start: 2, t_end: 1}\n",
     "disturbances[0].t_end", "1.0", "after t_start", 2),
    ("bool-as-number", "controller:\n  gains:\n    K_F: yes\n", "controller.gains.K_F", "true", "true/false", 3),
    ("infinite", "simulation:\n  t_end: .inf\n", "simulation.t_end", ".inf", "finite", 2),
    ("nan", "simulation:\n  dt: .nan\n", "simulation.dt", ".nan", "finite", 2),
    ("steps-overflow", "simulation: {t_end: 1.0e+300, dt: 1.0e-300}\n", "simulation.dt", "1.0e-300", "1e10", 1),
    ("not-whole-steps", "simulation: {t_end: 0.0105, dt: 0.001}\n", "simulation.t_end", "0.0105", "whole number", 1),
    ("both-deg-and-rad", "reference:\n  path: {start_deg: 10, start_rad: 0.1}\n",
     "reference.path.start_rad", "0.1", "not both", 2),
    ("mf-centres-length",
     "controller:\n  compensator:\n    subsystems:\n      - target: g1\n        output: 1\n"
     "        inputs: [{signal: theta, centres: [1, 2]}, {signal: dv}]\n",
     "controller.compensator.subsystems[0].inputs[0].centres", "[1.0, 2.0]", "n = 3", 6),
    ("mf-bad-signal",
     "controller:\n  compensator:\n    subsystems:\n      - target: g1\n        output: 1\n"
     "        inputs: [{signal: foo}, {signal: dv}]\n",
     "controller.compensator.subsystems[0].inputs[0].signal", "'foo'", "theta", 6),
    ("bad-name", "name: my run\n", "name", "'my run'", "pattern", 1),
    ("sampled-only", "simulation: {controller_dt: 0.002}\n", "simulation.controller_dt", "0.002", "sampled", 1),
]


@pytest.mark.parametrize("text,path,value,reason,line", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_file_one_line_with_path_value_reason_and_line(tmp_path, text, path, value, reason, line):
    f = tmp_path / "exp.yaml"
    f.write_text(text)
    lines = problems(path=f)
    assert len(lines) == 1, lines
    msg = lines[0]
    assert msg.startswith(f"{f}:{line}: {path}"), msg
    head = msg[len(f"{f}:{line}: "):]
    assert head.split(" = ")[0].split(":")[0] == path, msg  # the path, not a prefix of a longer one
    assert value in msg and reason in msg, msg


def test_yaml_syntax_error_gives_its_line(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("name: x\nplant:\n  m1: 1\n   m2: 2\nseed: 0\n")
    (msg,) = problems(path=f)
    assert msg.startswith(f"{f}:4: ") and "YAML syntax error" in msg


def test_unclosed_flow_sequence_is_a_syntax_error():
    (msg,) = problems("name: x\nplant: {m1: [1\n")
    assert "YAML syntax error" in msg


@pytest.mark.parametrize("text,reason", [
    ("", "empty"),
    ("# only a comment\n", "empty"),
    ("- a\n- b\n", "mapping"),
    ("just a string\n", "mapping"),
])
def test_file_that_is_not_a_mapping(text, reason):
    (msg,) = problems(text)
    assert reason in msg


def test_missing_and_unreadable_files(tmp_path):
    (msg,) = problems(path=tmp_path / "nope.yaml")
    assert str(tmp_path / "nope.yaml") in msg and "cannot read" in msg
    (msg,) = problems(path=tmp_path)  # a folder
    assert "is a folder" in msg
    b = tmp_path / "bin.yaml"
    b.write_bytes(b"\xff\xfe\x00\x01")
    (msg,) = problems(path=b)
    assert "not a text file" in msg


def test_several_problems_give_several_lines(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("name: x\nplant:\n  m1: -1\n  mm: 2\ncontroller:\n  gains:\n    K_F: x\n    K_D: [1, y]\n")
    lines = problems(path=f)
    assert len(lines) == 4, lines
    got = {ln.split(": ", 2)[1].split(" = ")[0]: ln for ln in lines}
    assert set(got) == {"plant.m1", "plant.mm", "controller.gains.K_F", "controller.gains.K_D[1]"}
    assert got["plant.m1"].startswith(f"{f}:3: ") and "= -1" in got["plant.m1"]
    assert got["plant.mm"].startswith(f"{f}:4: ") and "unknown key" in got["plant.mm"]
    assert got["controller.gains.K_F"].startswith(f"{f}:7: ")
    assert got["controller.gains.K_D[1]"].startswith(f"{f}:8: ") and "'y'" in got["controller.gains.K_D[1]"]


def test_booleans_are_not_numbers_and_all_are_reported():
    lines = problems("seed: yes\ncontroller:\n  gains: {K_F: on, Lambda: -1, K_D: [1, no]}\n"
                     "  adaptation: {weights: false}\n")
    paths = sorted(ln.split(": ", 2)[1].split(" = ")[0] for ln in lines)
    assert paths == ["controller.gains.K_D[1]", "controller.gains.K_F", "controller.gains.Lambda", "seed"]
    assert sum("true/false" in ln for ln in lines) == 3
    assert load_experiment(text="controller: {adaptation: {weights: off}}\n").controller.adaptation.weights is False


def test_problem_lines_never_contain_newlines():
    lines = problems("name: x\ndescription: 3\nseed: [1, 2]\n")
    assert len(lines) == 2 and all("\n" not in ln for ln in lines)


# ----------------------------------------------------------------------------- --set

def test_set_scalar_list_and_nested():
    exp = load_experiment(HEADLINE, sets=[
        "controller.gains.K_F=0.5", "controller.gains.K_D=[5, 5]", "simulation.initial.dtheta=0.25",
        "reference.path.profile=cycloidal", "seed=7", "simulation.limits.speed=1e-3"])
    assert exp.controller.gains.K_F == 0.5
    assert exp.controller.gains.K_D == (5.0, 5.0)
    assert exp.simulation.initial.dtheta == 0.25
    assert exp.reference.path.profile == "cycloidal"
    assert exp.seed == 7 and isinstance(exp.seed, int)
    assert exp.simulation.limits.speed == 1e-3
    base = load_experiment(HEADLINE)
    assert base.controller.gains.K_F != 0.5 and base.simulation.initial.dtheta == 0.0


def test_set_list_element_and_flow_mapping():
    exp = load_experiment(HEADLINE, sets=["controller.gains.K_D[0]=3"])
    assert exp.controller.gains.K_D == (3.0, load_experiment(HEADLINE).controller.gains.K_D[1])
    exp = load_experiment(HEADLINE, sets=["disturbances=[{type: payload, t: 1.0, mass: 0.2}]"])
    assert exp.disturbances[0].type == "payload" and exp.disturbances[0].mass == 0.2


def test_set_last_one_wins():
    exp = load_experiment(HEADLINE, sets=["simulation.t_end=0.5", "simulation.t_end=0.25"])
    assert exp.simulation.t_end == 0.25


def test_set_value_validated_again():
    (msg,) = problems(path=HEADLINE, sets=["controller.gains.K_F=-1"])
    assert msg.startswith("--set controller.gains.K_F: controller.gains.K_F = -1: ")
    (msg,) = problems(path=HEADLINE, sets=["constraint.radius=0.05"])
    assert "--set constraint.radius" in msg and "unreachable" in msg and "0.05" in msg
    (msg,) = problems(path=HEADLINE, sets=["controller.gains.K_D=[5]"])
    assert "controller.gains.K_D" in msg
    (msg,) = problems(path=HEADLINE, sets=["simulation.t_end=.inf"])
    assert "simulation.t_end" in msg and "finite" in msg


@pytest.mark.parametrize("item,path,reason", [
    ("controller.gains.K_X=1", "controller.gains.K_X", "no such setting"),
    ("controller.gainz.K_F=1", "controller.gainz.K_F", "no such setting"),
    ("foo.bar=1", "foo.bar", "no such setting"),
    ("simulation.initial.speed=2", "simulation.initial.speed", "no such setting"),
    ("controller.gains.K_F.x=1", "controller.gains.K_F.x", "controller.gains.K_F is not a section"),
    ("controller.gains.K_D[5]=3", "controller.gains.K_D[5]", "out of range"),
    ("controller.gains[0]=3", "controller.gains[0]", "controller.gains is not a list"),
    ("disturbances[0].amplitude=1", "disturbances[0].amplitude", "out of range"),
    ("controller.gains", "controller.gains", "path.to.key=value"),
    ("controller..K_F=1", "controller..K_F", "not a valid path"),
    ("=3", "(top level)", "not a valid path"),
    ("controller.gains.K_F=[1", "controller.gains.K_F", "not valid YAML"),
])
def test_set_bad_path(item, path, reason):
    (msg,) = problems(path=HEADLINE, sets=[item])
    assert msg.startswith("--set"), msg  # blamed on the override, not the file
    assert path in msg and reason in msg, msg


def test_set_list_element_blamed_on_the_set():
    (msg,) = problems(path=HEADLINE, sets=["controller.gains.K_D[1]=-3"])
    assert msg.startswith("--set controller.gains.K_D[1]: controller.gains.K_D = [")
    assert "-3.0" in msg and ">= 0" in msg


def test_set_on_a_scalar_that_a_set_replaced():
    lines = problems(path=HEADLINE, sets=["controller=3", "controller.gains.K_F=1"])
    assert len(lines) == 2, lines
    assert any(ln.startswith("--set: controller.gains.K_F = 1: controller is not a section") for ln in lines)
    assert any(ln.startswith("--set controller: controller = 3: ") for ln in lines)


def test_several_bad_sets_give_several_lines():
    lines = problems(path=HEADLINE, sets=["plant.m1=0", "plant.m2=-1", "simulation.bogus=1"])
    assert len(lines) == 3
    for key in ("plant.m1", "plant.m2", "simulation.bogus"):
        assert sum(ln.startswith(f"--set {key}: ") for ln in lines) == 1, lines


# ----------------------------------------------------------------------------- resolution

VARIANTS = [
    "name: lumped\nplant: {a1: 0.2, a2: 0.05, a3: 0.02, a4: 0.1, a5: 0.1, a6: 5.0, a7: 1.0}\n",
    "name: radians\nreference: {path: {start_rad: 0.5, end_rad: 2.0, profile: trapezoidal}}\n",
    "name: explicit\ncontroller: {compensator: {initial_weights: explicit, subsystems: "
    "[{target: g1, output: 1, inputs: [{signal: theta, n: 2}, {signal: dv, n: 2}], weights: [1, 2, 3, 4]}]}}\n",
    "name: events\ndisturbances: [{type: parameter_change, t: 1, scale: {a1: 2}}, "
    "{type: torque_noise, joint: 2, rms: 0.1}, {type: force_noise, rms: 0.5, unit: N}]\n",
    "name: sampled\nsimulation: {controller: sampled, controller_dt: 0.002}\n",
    "{}\n",
]


def _round_trip(exp: Experiment) -> None:
    res = resolve(exp)
    text = dump_yaml(res)
    again = load_experiment(text=text)
    assert again == res
    assert resolve(again) == res
    assert dump_yaml(resolve(again)) == text
    assert res.controller.compensator.subsystems  # resolution filled the rule base
    for sub in res.controller.compensator.subsystems:
        for inp in sub.inputs:
            assert inp.range is not None or inp.centres is not None


@pytest.mark.parametrize("path", EXPERIMENTS, ids=[p.stem for p in EXPERIMENTS])
def test_resolved_round_trip_experiments(path):
    _round_trip(load_experiment(path))


@pytest.mark.parametrize("text", VARIANTS)
def test_resolved_round_trip_variants(text):
    _round_trip(load_experiment(text=text))


def test_every_shipped_experiment_is_named_after_its_file_and_documented():
    """A run goes to results/<name>/, so each file's name is its stem (two files cannot collide),
    and the manual's experiments page mentions every shipped file (``<stem>.yaml``)."""
    readme = (ROOT / "docs" / "experiments.md").read_text()
    assert {"headline", "paper", "headline-cosim"} <= {p.stem for p in EXPERIMENTS}
    for p in EXPERIMENTS:
        assert yaml.safe_load(p.read_text())["name"] == p.stem, p
        assert f"{p.stem}.yaml" in readme, f"{p.name} is not mentioned in docs/experiments.md"


def test_defaults_are_filled_into_the_resolved_file():
    res = yaml.safe_load(dump_yaml(resolve(load_experiment(text="plant: {m1: 2.0, l1: 0.5}\n"))))
    assert res["plant"]["lc1"] == 0.25 and res["plant"]["I1"] == pytest.approx(2.0 * 0.25 / 12)


# ----------------------------------------------------------------------------- reference docs

def schema_field_paths(schema: dict) -> set[tuple[str, str | None]]:
    """(path, event type or None) for every field in the JSON Schema (lists as ``[i]``)."""
    defs = schema.get("$defs", {})
    out: set[tuple[str, str | None]] = set()

    def deref(node):
        while "$ref" in node:
            node = defs[node["$ref"].rsplit("/", 1)[-1]]
        return node

    def fields(node, prefix, variant):
        for name, sub in deref(node).get("properties", {}).items():
            out.add((prefix + name, variant))
            visit(sub, prefix + name, variant)

    def visit(node, path, variant):
        node = deref(node)
        if "properties" in node:
            fields(node, path + ".", variant)
        for alt in node.get("anyOf", []):
            visit(alt, path, variant)
        for it in ([node["items"]] if isinstance(node.get("items"), dict) else []) + node.get("prefixItems", []):
            visit(it, path + "[i]", variant)
        if "oneOf" in node:  # a discriminated union: the events
            for alt in node["oneOf"]:
                alt = deref(alt)
                tag = alt["properties"]["type"]["const"]
                fields(alt, path + ".", tag)

    fields(schema, "", None)
    return out


def test_markdown_lists_every_schema_field():
    md = schema_markdown()
    paths = schema_field_paths(Experiment.model_json_schema())
    assert len(paths) > 80
    assert any(v is not None for _, v in paths)
    missing = []
    for path, variant in sorted(paths, key=str):
        if variant is None:
            if f"`{path}`" not in md and f"**{path}**" not in md:
                missing.append(path)
        else:
            key = path.rsplit(".", 1)[-1]
            if key == "type":
                if f"| {variant} |" not in md:
                    missing.append(f"{variant}")
            elif f"| {variant} | `{key}` |" not in md:
                missing.append(f"{variant}: {key}")
    assert not missing, missing


def test_markdown_rows_are_well_formed():
    for row in schema_markdown().splitlines():
        if row.startswith("|"):
            assert row.endswith("|") and row.count("|") - row.count("\\|") == 6, row


def test_json_schema_accepts_the_shipped_files_and_refuses_a_bad_value():
    """The JSON Schema editors get (nfexp schema) agrees with the loader: every shipped file is
    valid against it, and values the loader refuses (a negative K_F, an unknown key, a wrong
    literal) are invalid against it too."""
    import jsonschema

    s = json.loads(json.dumps(Experiment.model_json_schema()))
    check = jsonschema.Draft202012Validator(s)
    for p in EXPERIMENTS:
        errs = list(check.iter_errors(yaml.safe_load(p.read_text())))
        assert not errs, (p.name, [e.message for e in errs][:3])
    base = yaml.safe_load((ROOT / "experiments" / "headline.yaml").read_text())
    for path, value in ((("controller", "gains", "K_F"), -1.0), (("plant", "mass_typo"), 1.0),
                        (("controller", "compensator", "type"), "fuzzy")):
        bad = json.loads(json.dumps(base))
        cur = bad
        for k in path[:-1]:
            cur = cur[k]
        cur[path[-1]] = value
        assert list(check.iter_errors(bad)), path
        with pytest.raises(ConfigError):
            load_experiment(text=yaml.safe_dump(bad))


@pytest.mark.parametrize("text,sets,want", [
    ("name: x\ncontroler: {}\n", [], "controler = {}: unknown key (did you mean controller?)"),
    ("name: x\ncontroller:\n  gains: {K_FF: 1}\n", [], "unknown key (did you mean controller.gains.K_F?)"),
    ("disturbances:\n  - {type: torque_step, joint: 1, t_strat: 1.0, amplitude: 0.5}\n", [],
     "disturbances[0].t_strat = 1.0: unknown key (did you mean disturbances[0].t_start?)"),
    ("name: x\n", ["simulation.t_ed=3"], "--set simulation.t_ed: simulation.t_ed = 3: no such setting (did you mean simulation.t_end?)"),
    ("name: x\n", ["contrller.gains.K_F=1"], "no such setting (did you mean controller?)"),
    ("name: x\n", ["disturbances=[{type: payload, t: 1, mas: 0.1}]"], "(did you mean disturbances[0].mass?)"),
])
def test_did_you_mean(tmp_path, text, sets, want):
    """An unknown key close to a known one (difflib, against the schema's keys at that place) is named."""
    f = tmp_path / "e.yaml"
    f.write_text(text)
    msgs = problems(path=f, sets=sets)
    assert any(want in m for m in msgs), msgs


def test_no_suggestion_for_a_key_like_none(tmp_path):
    f = tmp_path / "e.yaml"
    f.write_text("name: x\ncontroller:\n  gains: {zzzz: 1}\n")
    (msg,) = problems(path=f)
    assert msg.endswith("unknown key"), msg
