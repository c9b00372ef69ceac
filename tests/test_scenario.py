"""Scenario files: every bad file is refused before anything runs, naming the file and the key."""

import textwrap

import pytest

from dgvf.core.scenario import ScenarioError, builtin_names, load
from dgvf.core.sim import simulate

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


#: a third behaviour for GOOD
WAVE = textwrap.dedent("""
    [[behaviours]]
    name = "wave"
    curve = { type = "circle", radius = 0.5 }
    speed = 1.0
""")
#: a pinned target on GOOD's f (speeds.w1 = 0.5)
PINNED = textwrap.dedent("""
    [speeds]
    w1 = 0.5
    [target]
    motion = { type = "path", curve = { type = "circle", radius = 3.0 }, rate = 0.5 }
    leader = true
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
    (('orbit = { type = "circle", radius = 1.0 }',
      'orbit = { type = "polar", r = "2 + q*sin(s)" }'),
     "groups[0].orbit.r", "unknown name 'q'"),
    # 7. a graph without a spanning tree
    (('[graph]\ntype = "ring"', '[graph]\ntype = "edges"\nedges = [[0, 1], [2, 3]]'),
     "graph", "not connected (no spanning tree)"),
    # 8. a list that does not match the group
    (('w2_offset = "2*pi*i/4"', "w2_offset = [0.0, 1.0]"), "groups[0].w2_offset",
     "2 values for a group of 4"),
    # 9. a 3D curve in a 2D scenario
    (('orbit = { type = "circle", radius = 1.0 }',
      'orbit = { type = "lissajous", amplitude = [1, 1, 1], frequency = [1, 2, 3] }'),
     "groups[0].orbit.amplitude", "non-zero z component"),
    # 10. following the target without a target
    (('curve = { type = "circle", radius = 3.0 }', "target = {}"), "interception.target",
     "no [target] section"),
    # 11. both a curve and the target
    (('curve = { type = "circle", radius = 3.0 }',
      'curve = { type = "circle", radius = 3.0 }\ntarget = {}'),
     "interception", "exactly one of"),
    # 12. reordering without a delay (netem's rule)
    (("[graph]", "[faults]\nreorder = { percent = 10 }\n[graph]"), "faults.reorder",
     "needs a delay"),
    # 13. a percentage out of range
    (("[graph]", "[faults]\nloss = { percent = 120 }\n[graph]"), "faults.loss.percent", "<= 100"),
    # 14. a fault on a robot that does not exist
    (("[graph]", "[[faults.links]]\nto = [9]\nloss = { percent = 5 }\n[graph]"),
     "faults.links[0].to", "robot 9 does not exist"),
    # 15. a replay file that does not exist
    (("[graph]", '[target]\nmotion = { type = "replay", file = "nope.csv" }\n[graph]'),
     "target.motion.file", "nope.csv"),
    # 16. duplicate group names
    (("[graph]",
      '[[groups]]\nname = "a"\ncount = 1\norbit = { type = "circle", radius = 1.0 }\n[graph]'),
     "groups[1].name", "duplicate group name"),
    # 17. text counts that do not add up
    (('orbit = { type = "circle", radius = 1.0 }',
      'orbit = { type = "text", text = "HI", height = 2.0, counts = [2, 3] }'),
     "groups[0].orbit.counts", "add up to 5, the group has 4"),
    # 18. a missing required key
    (("dimension = 2\n", ""), "(top level)", "missing required field `dimension`"),
    # 19. a group overriding a behaviour that does not exist
    (("[graph]", WAVE + '[groups.behaviours.wav]\noffset = 1.0\n[graph]'),
     "groups[0].behaviours.wav", "no behaviour named 'wav' in [[behaviours]] (defined: wave)"),
    # 20. a behaviour without a curve for a group
    (("[graph]", WAVE.replace('curve = { type = "circle", radius = 0.5 }\n', "") + "[graph]"),
     "groups[0].behaviours.wave.curve", "behaviour 'wave' has no curve for group 'a'"),
    # 21. two behaviours of one name
    (("[graph]", WAVE + WAVE + "[graph]"), "behaviours[1].name", "duplicate behaviour name 'wave'"),
    # 22. a fleet-wide list of the wrong length
    (("[graph]", WAVE.replace("speed = 1.0", "speed = 1.0\noffset = [0.0, 1.0, 2.0]") + "[graph]"),
     "behaviours[0].offset", "3 values for a fleet of 4 robots"),
    # 23. a behaviour's curve out of the plane of a 2D scenario
    (("[graph]", WAVE.replace('{ type = "circle", radius = 0.5 }',
                              '{ type = "lissajous", amplitude = [0, 0, 1], '
                              'frequency = [0, 0, 1] }') + "[graph]"),
     "behaviours[0].curve.amplitude", "non-zero z component"),
    # 24. a directed graph without a spanning tree
    (('[graph]\ntype = "ring"',
      '[graph]\ntype = "edges"\ndirected = true\nedges = [[0, 1], [2, 3], [1, 2]]\n'
      '[[groups]]\nname = "b"\ncount = 1\norbit = { type = "circle", radius = 1.0 }'),
     "graph", "robot 0, which reaches the most, does not reach robots 4"),
    # 25. a pinned target whose path is not known
    (("[graph]", '[target]\nmotion = { type = "fixed", point = [0, 0] }\nleader = true\n[graph]'),
     "target.motion", "a pinned target (target.leader) needs its path known"),
    # 26. a pinned target on another path than f
    (("[graph]", PINNED.replace("radius = 3.0 }, rate", "radius = 4.0 }, rate") + "[graph]"),
     "target.motion.curve", "differs from interception.curve"),
    # 27. a pinned target whose parameter runs at another speed than w1*'
    (("[graph]", PINNED.replace("rate = 0.5", "rate = 0.7") + "[graph]"),
     "target.motion.rate", "0.7 differs from speeds.w1 = 0.5"),
    # 28. a leader heard by a robot that does not exist
    (("[graph]", PINNED.replace("leader = true", "leader = { robots = [0, 7] }") + "[graph]"),
     "target.leader.robots", "robot 7 does not exist (0..3)"),
    # 29. a leader from which some robots cannot be reached (a directed chain 0 -> 1 -> 2 -> 3)
    (('[graph]\ntype = "ring"', PINNED.replace("leader = true", "leader = { robots = [2] }")
      + '[graph]\ntype = "path"\ndirected = true'),
     "target.leader.robots", "robots 0, 1 cannot be reached from the leader"),
])

def test_bad_files_are_refused_with_the_key_at_fault(tmp_path, change, key, fragment):
    old, new = change
    assert old in GOOD
    refuse(tmp_path, GOOD.replace(old, new, 1), key, fragment)


def test_a_pinned_target_needs_f_to_be_its_path(tmp_path):
    text = GOOD.replace('curve = { type = "circle", radius = 3.0 }', "target = {}", 1)
    refuse(tmp_path, text.replace("[graph]", PINNED + "[graph]"), "interception.target",
           "followed through its parameter w1_L")


def test_toml_syntax_errors_name_the_file(tmp_path):
    p = write(tmp_path, GOOD + "\n[graph\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load(p)


def test_an_unknown_name_lists_the_built_ins():
    with pytest.raises(ScenarioError, match=r"built-ins: .*paper-enclosing"):
        load("paper-enclosin")


def test_replay_errors_name_the_line(tmp_path):
    (tmp_path / "t.csv").write_text("t,x,y\n0,0,0\n1,1,oops\n")
    replay = '[target]\nmotion = { type = "replay", file = "t.csv" }\n[graph]'
    text = GOOD.replace("[graph]", replay)
    with pytest.raises(ScenarioError, match=r"t.csv:3: not a number"):
        load(write(tmp_path, text))


def test_overrides_are_validated_like_the_file(tmp_path):
    p = write(tmp_path, GOOD)
    assert load(p, ["gains.kc1=3.5"]).spec.gains.kc1 == 3.5
    assert load(p, ["groups[0].count=6"]).count == 6
    with pytest.raises(ScenarioError, match=r"gains\.kc1"):
        load(p, ["gains.kc1=-1"])
    with pytest.raises(ScenarioError, match="unknown field `heading`"):
        load(p, ["robot.heading=proportional"])


@pytest.mark.parametrize("name", builtin_names())
def test_built_in_scenarios_load(name):
    s = load(name)
    assert s.name == name and s.count >= 2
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


def test_the_documented_example_is_a_valid_scenario_that_converges(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).parent.parent / "docs" / "scenarios.md").read_text()
    example = doc.split("## A complete example", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    s = load(write(tmp_path, example, "example.toml"))
    assert s.name == "three-petals" and s.count == 6 and s.tracks_target
    assert s.spec.faults.links[0].from_ == [1, 5]
    summary = simulate(s).summary()  # and it converges within its own duration
    assert summary["converged_at"] is not None and summary["converged_at"] < s.spec.duration - 10.0, summary


def test_behaviours_resolve_per_group_with_fleet_wide_defaults(tmp_path):
    text = GOOD.replace("[graph]", WAVE.replace("speed = 1.0", 'speed = 1.0\nkc = 2.5\n'
                                                'offset = "0.5*i"\ninitial = [1.0, 2.0, 3.0, 4.0]')
                        + '[[groups]]\nname = "b"\ncount = 2\n'
                        'orbit = { type = "circle", radius = 1.0 }\n'
                        '[groups.behaviours.wave]\ncurve = { type = "ellipse", a = 0.2, b = 0.1 }\n'
                        'offset = [7.0, 8.0]\n[graph]')
    text = text.replace("w2_offset", "behaviours = {}\nw2_offset", 1)
    s = load(write(tmp_path, text.replace("initial = [1.0, 2.0, 3.0, 4.0]",
                                          "initial = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]")))
    assert s.m == 3 and s.behaviour_names == ("interception", "orbit", "wave")
    assert s.speeds == (0.0, 0.0, 1.0) and s.kc == (1.0, 1.0, 2.5)
    assert s.w_ref[2] == [0.0, 0.5, 1.0, 1.5, 7.0, 8.0]   # group b overrides the offsets
    assert [s.initial_state(i)[-1] for i in range(6)] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert len(s.initial_state(0)) == 2 + 1 + 3
    a, b = s.robot_dynamics(0), s.robot_dynamics(4)
    assert a.m == b.m == 3 and a.curves[2] != b.curves[2]
    assert s.delta(5, 1) == (0.0, s.w2_ref[5] - s.w2_ref[1], 7.5)


def test_directed_graphs_from_the_file(tmp_path):
    s = load(write(tmp_path, GOOD.replace('[graph]\ntype = "ring"',
                                          '[graph]\ntype = "star"\ncenter = 2\ndirected = true')))
    assert s.graph.directed and s.graph.neighbours[2] == () and s.graph.neighbours[0] == (2,)
    s = load(write(tmp_path, GOOD.replace('[graph]\ntype = "ring"',
                                          '[graph]\ntype = "edges"\ndirected = true\n'
                                          'edges = [[0, 1], [1, 2], [2, 3], [3, 0]]')))
    assert s.graph.neighbours == ((3,), (0,), (1,), (2,))


def test_a_pinned_target_defaults_to_every_robot_and_kc1(tmp_path):
    text = GOOD.replace("[graph]", PINNED + "[graph]")
    p = write(tmp_path, text.replace("[speeds]", "[gains]\nkc1 = 4.0\n[speeds]"))
    s = load(p)
    assert s.leader.robots == (0, 1, 2, 3) and s.leader.kc == 4.0
    assert s.leader.parameter(2.0) == pytest.approx(1.0) and s.leader_gain(1) == 4.0
    assert load(p, ["target.leader=false"]).leader is None
    some = load(p, ["target.leader={robots=[1], kc=0.5}"])
    assert some.leader.robots == (1,) and some.leader_gain(0) == 0.0 and some.leader_gain(1) == 0.5


def test_paper_enclosing_is_pinned_and_keeps_the_papers_variant_by_a_key():
    s = load("paper-enclosing")
    assert s.leader is not None and s.leader.robots == tuple(range(10))
    assert load("paper-enclosing", ["target.leader=false"]).leader is None
