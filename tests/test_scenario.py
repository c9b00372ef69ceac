"""Scenario files: every bad file is refused before anything runs, naming the file and the key."""

import textwrap

import pytest

from dgvf.core.scenario.build import ScenarioError, builtin_names, load

GOOD = textwrap.dedent("""
    name = "t"
    dimension = 2
    duration = 1.0
    [interception]
    curve = { type = "circle", radius = 3.0 }
    [[groups]]
    name = "a"
    count = 4
    orbit = { type = "circle", radius = 1.0 }
    w2_offset = "2*pi*i/4"
    [graph]
    type = "ring"
""")


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def refuse(tmp_path, text, key, fragment):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load(p)
    err = info.value
    assert err.source == str(p)
    assert err.key == key, str(err)
    assert fragment in err.message, str(err)
    assert str(p) in str(err) and key in str(err)


def test_the_good_file_loads(tmp_path):
    s = load(write(tmp_path, GOOD))
    assert s.count == 4 and len(s.graph.edges) == 4
    assert s.w2_ref[2] == pytest.approx(3.141592653589793)


@pytest.mark.parametrize("change, key, fragment", [
    # 1. unknown key
    (("[graph]", "[graph]\ncolour = 'red'"), "graph", "unknown field `colour`"),
    # 2. wrong type
    (("duration = 1.0", 'duration = "long"'), "duration", "Expected `float`"),
    # 3. unknown curve type, with the choices
    (('orbit = { type = "circle", radius = 1.0 }', 'orbit = { type = "circel", radius = 1.0 }'),
     "groups[0].orbit.type", "expected one of: constant, points, text"),
    # 4. out-of-range value
    (('orbit = { type = "circle", radius = 1.0 }', 'orbit = { type = "circle", radius = -1.0 }'),
     "groups[0].orbit.radius", "> 0"),
    # 5. an expression that could run code
    (('w2_offset = "2*pi*i/4"', 'w2_offset = "__import__(\'os\')"'),
     "groups[0].w2_offset", "'__import__' is not an allowed function"),
    # 6. an expression with an unknown name, in a curve
    (('orbit = { type = "circle", radius = 1.0 }', 'orbit = { type = "polar", r = "2 + q*sin(s)" }'),
     "groups[0].orbit.r", "unknown name 'q'"),
    # 7. a graph without a spanning tree
    (('[graph]\ntype = "ring"', '[graph]\ntype = "edges"\nedges = [[0, 1], [2, 3]]'),
     "graph", "not connected (no spanning tree)"),
    # 8. a list that does not match the group
    (('w2_offset = "2*pi*i/4"', "w2_offset = [0.0, 1.0]"), "groups[0].w2_offset", "2 values for a group of 4"),
    # 9. a 3D curve in a 2D scenario
    (('orbit = { type = "circle", radius = 1.0 }', 'orbit = { type = "lissajous", amplitude = [1, 1, 1], frequency = [1, 2, 3] }'),
     "groups[0].orbit.amplitude", "non-zero z component"),
    # 10. following the target without a target
    (('curve = { type = "circle", radius = 3.0 }', "target = {}"), "interception.target", "no [target] section"),
    # 11. both a curve and the target
    (('curve = { type = "circle", radius = 3.0 }', 'curve = { type = "circle", radius = 3.0 }\ntarget = {}'),
     "interception", "exactly one of"),
    # 12. reordering without a delay (netem's rule)
    (("[graph]", "[faults]\nreorder = { percent = 10 }\n[graph]"), "faults.reorder", "needs a delay"),
    # 13. a percentage out of range
    (("[graph]", "[faults]\nloss = { percent = 120 }\n[graph]"), "faults.loss.percent", "<= 100"),
    # 14. a fault on a robot that does not exist
    (("[graph]", "[[faults.links]]\nto = [9]\nloss = { percent = 5 }\n[graph]"), "faults.links[0].to", "robot 9 does not exist"),
    # 15. a replay file that does not exist
    (("[graph]", '[target]\nmotion = { type = "replay", file = "nope.csv" }\n[graph]'), "target.motion.file", "nope.csv"),
    # 16. duplicate group names
    (("[graph]", '[[groups]]\nname = "a"\ncount = 1\norbit = { type = "circle", radius = 1.0 }\n[graph]'),
     "groups[1].name", "duplicate group name"),
    # 17. text counts that do not add up
    (('orbit = { type = "circle", radius = 1.0 }', 'orbit = { type = "text", text = "HI", height = 2.0, counts = [2, 3] }'),
     "groups[0].orbit.counts", "add up to 5, the group has 4"),
    # 18. a missing required key
    (("dimension = 2\n", ""), "(top level)", "missing required field `dimension`"),
])
def test_bad_files_are_refused_with_the_key_at_fault(tmp_path, change, key, fragment):
    old, new = change
    assert old in GOOD
    refuse(tmp_path, GOOD.replace(old, new, 1), key, fragment)


def test_toml_syntax_errors_name_the_file(tmp_path):
    p = write(tmp_path, GOOD + "\n[graph\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load(p)


def test_an_unknown_name_lists_the_built_ins():
    with pytest.raises(ScenarioError, match="built-ins: .*paper-enclosing"):
        load("paper-enclosin")


def test_replay_errors_name_the_line(tmp_path):
    (tmp_path / "t.csv").write_text("t,x,y\n0,0,0\n1,1,oops\n")
    text = GOOD.replace("[graph]", '[target]\nmotion = { type = "replay", file = "t.csv" }\n[graph]')
    with pytest.raises(ScenarioError, match=r"t.csv:3: not a number"):
        load(write(tmp_path, text))


def test_overrides_are_validated_like_the_file(tmp_path):
    p = write(tmp_path, GOOD)
    assert load(p, ["gains.kc1=3.5"]).spec.gains.kc1 == 3.5
    assert load(p, ["groups[0].count=6"]).count == 6
    with pytest.raises(ScenarioError, match="gains.kc1"):
        load(p, ["gains.kc1=-1"])
    with pytest.raises(ScenarioError, match="unknown field `heading`"):
        load(p, ["robot.heading=proportional"])


@pytest.mark.parametrize("name", builtin_names())
def test_built_in_scenarios_load(name):
    s = load(name)
    assert s.name == name and s.count >= 5
    assert s.spec.duration <= 120


def test_initial_conditions_are_the_same_in_every_process():
    a, b = load("paper-formation"), load("paper-formation")
    assert [a.initial_state(i) for i in range(82)] == [b.initial_state(i) for i in range(82)]
    assert len({a.initial_state(i)[:3] for i in range(82)}) == 82


def test_the_papers_offsets():
    s = load("paper-formation")
    assert [g.count for g in s.groups] == [13, 7, 18, 10, 17, 17]
    assert [s.w1_ref[g.start] for g in s.groups] == [0, 10, 20, 30, 40, 50]
    c = load("paper-circumnavigation")
    assert c.w2_ref[26] == pytest.approx(26 * 6 * 3.141592653589793 / 27)


def test_the_documented_example_is_a_valid_scenario(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).parent.parent / "docs" / "scenarios.md").read_text()
    example = doc.split("## A complete example", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    s = load(write(tmp_path, example, "example.toml"))
    assert s.name == "three-petals" and s.count == 6 and s.tracks_target
    assert s.spec.faults.links[0].from_ == [1, 5]
