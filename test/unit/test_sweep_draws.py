"""The sweep's draws (DESIGN 21): within the stated ranges, a function of (seed, index) only."""
import copy
import json
import pathlib

import pytest
from wmr_adp_control.config import load_scenario
from wmr_adp_control.tools.sweep.draws import draw, for_plant, overrides, parse_spec
from wmr_adp_control.tools.sweep.runner import base_values, plan
from wmr_sim.paramspec import ConfigError
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
SWEEP = ROOT / 'config' / 'sweep.yaml'
BASE = ROOT / 'config' / 'wmr.yaml'


@pytest.fixture(scope='module')
def doc():
    return yaml.safe_load(SWEEP.read_text(encoding='utf-8'))


@pytest.fixture(scope='module')
def spec(doc):
    return parse_spec(doc)


def test_the_shipped_file_draws_every_kind(spec):
    assert {p.kind for p in spec.params} == {'uniform', 'relative', 'scale', 'shift', 'integer'}
    assert any(p.index is not None for p in spec.params)


def test_draws_stay_within_their_ranges(spec):
    for index in range(200):
        drawn = draw(spec, 7, index)
        assert set(drawn) == {p.name for p in spec.params}
        for p in spec.params:
            assert p.lo <= drawn[p.name] <= p.hi, (p.name, drawn[p.name])
            if p.kind == 'integer':
                assert isinstance(drawn[p.name], int)


def test_relative_draws_cover_both_sides(spec):
    mass = [draw(spec, 3, i)['body_mass'] for i in range(100)]
    assert min(mass) < -0.2 and max(mass) > 0.2      # +-30 % is used, not a corner of it


def test_same_seed_and_index_give_the_same_draw_in_any_order(spec):
    forward = [draw(spec, 11, i) for i in range(20)]
    backward = [draw(spec, 11, i) for i in reversed(range(20))][::-1]
    assert forward == backward
    assert draw(spec, 11, 5) == forward[5]


def test_different_index_or_seed_gives_a_different_draw(spec):
    a, b, c = draw(spec, 11, 0), draw(spec, 11, 1), draw(spec, 12, 0)
    for p in spec.params:
        assert a[p.name] != b[p.name], p.name
        assert a[p.name] != c[p.name], p.name


def test_a_parameter_draw_does_not_depend_on_the_others(doc):
    fewer = copy.deepcopy(doc)
    params = fewer['sweep']['parameters']
    kept = list(params)[-3:]
    fewer['sweep']['parameters'] = {k: params[k] for k in reversed(kept)}
    full, part = draw(parse_spec(doc), 5, 9), draw(parse_spec(fewer), 5, 9)
    assert {k: full[k] for k in kept} == part


def test_overrides_apply_the_draws_to_the_base_scenario(spec):
    sc = load_scenario(str(BASE))
    base = base_values(sc, [p.key for p in spec.params])
    drawn = draw(spec, 2, 4)
    ov = overrides(spec, drawn, base)
    values = {o.split('=', 1)[0]: json.loads(o.split('=', 1)[1]) for o in ov}
    assert values['plant.robot.m_G'] == pytest.approx(10.0 * (1.0 + drawn['body_mass']))
    assert values['plant.slip.patch.x'] == pytest.approx(
        [1.0 + drawn['patch_shift_x'], 3.0 + drawn['patch_shift_x']])
    assert values['plant.disturbance.sinusoid.amplitude'] == pytest.approx(
        [drawn['dist_amplitude'], -drawn['dist_amplitude']])
    # Two draws on one list key (y and heading of the start) both apply.
    assert values['plant.initial_pose'] == pytest.approx(
        [0.0, -2.1 + drawn['start_offset_y'], drawn['start_heading']])
    assert values['plant.sensors.seed'] == drawn['sensor_seed']
    ran = load_scenario(str(BASE), ov)
    assert ran.sections['plant']['robot.m_G'] == values['plant.robot.m_G']   # exactly, via YAML
    # The plant carries the payload at G on top of the drawn body.
    assert ran.plant.params.robot.m_G == pytest.approx(
        values['plant.robot.m_G'] + values['plant.payload.mass'])
    assert ran.controller.params.tracking.nominal.m_G == 10.0             # the model unchanged


def test_plan_gives_every_method_the_same_draw(spec):
    jobs = plan(spec, str(BASE), 3, 2.0, 1, ('dob_adp', 'pid'))
    assert [(j.index, j.method) for j in jobs] == [
        (0, 'dob_adp'), (0, 'pid'), (1, 'dob_adp'), (1, 'pid'), (2, 'dob_adp'), (2, 'pid')]
    assert jobs[0].params == jobs[1].params != jobs[2].params
    assert jobs[0].overrides[:-1] == jobs[1].overrides[:-1]
    assert jobs[1].overrides[-1] == 'controller.method=pid'
    assert 'simulation.eval_window_s=[1.0, 2.0]' in jobs[0].overrides


def _bad(doc, path, value):
    bad = copy.deepcopy(doc)
    node = bad
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return bad


@pytest.mark.parametrize('path, value, named', [
    (('sweep', 'parameters', 'body_mass', 'relative'), 1.5, 'sweep.parameters.body_mass.relative'),
    (('sweep', 'parameters', 'payload_mass', 'uniform'), [5.0, 1.0],
     'sweep.parameters.payload_mass.uniform'),
    (('sweep', 'parameters', 'payload_mass', 'uniform'), 'wide',
     'sweep.parameters.payload_mass.uniform'),
    (('sweep', 'parameters', 'payload_mass', 'spread'), 1.0,
     'sweep.parameters.payload_mass.spread'),
    (('sweep', 'parameters', 'payload_mass', 'key'), 'payload.mass',
     'sweep.parameters.payload_mass.key'),
    (('sweep', 'parameters', 'sensor_seed', 'integer'), [0, 2.5],
     'sweep.parameters.sensor_seed.integer'),
    (('sweep', 'parameters', 'start_heading', 'index'), -1,
     'sweep.parameters.start_heading.index'),
    (('sweep', 'failure', 'saturation_s'), -1.0, 'sweep.failure.saturation_s'),
    (('sweep', 'failure', 'saturation'), 1.0, 'sweep.failure.saturation'),
    (('sweep', 'methods'), ['dob_adp', 'mpc'], 'sweep.methods'),
    (('sweep', 'eval_window'), [0.5, 1.5], 'sweep.eval_window'),
    (('sweep', 'runs'), 3, 'sweep.runs'),
    (('sweep',), KeyError, 'sweep'),
])
def test_a_bad_sweep_file_is_refused_naming_the_key(doc, path, value, named):
    with pytest.raises(ConfigError) as err:
        parse_spec(_bad(doc, path, value))
    assert str(err.value).startswith(named), str(err.value)


@pytest.mark.parametrize('path, value, named', [
    (('sweep', 'parameters', 'payload_mass', 'key'), 'plant.payload.mas',
     'sweep.parameters.payload_mass'),
    (('sweep', 'parameters', 'patch_slip', 'uniform'), [0.0, 1.5], 'sweep.parameters.patch_slip'),
    (('sweep', 'parameters', 'body_mass', 'index'), 0, 'sweep.parameters.body_mass.index'),
    (('sweep', 'parameters', 'start_heading', 'index'), 3, 'sweep.parameters.start_heading.index'),
])
def test_a_range_the_scenario_refuses_is_caught_before_any_run(doc, path, value, named):
    with pytest.raises(ConfigError) as err:
        plan(parse_spec(_bad(doc, path, value)), str(BASE), 2, 2.0, 1, ('dob_adp',))
    assert str(err.value).startswith(named), str(err.value)


# The plants (DESIGN 21, 24): a draw with `plants:` applies on those only.

ANALYTIC_ONLY = ('floor_slip', 'patch_slip', 'patch_shift_x', 'patch_shift_y', 'lateral_skid')
MUJOCO_ONLY = ('floor_mu', 'patch_mu', 'mj_patch_shift_x', 'mj_patch_shift_y')


def test_each_plant_draws_its_own_floor(spec):
    names = {plant: [p.name for p in for_plant(spec, plant).params]
             for plant in ('analytic', 'mujoco')}
    every = [p.name for p in spec.params]
    assert names['analytic'] == [n for n in every if n not in MUJOCO_ONLY]
    assert names['mujoco'] == [n for n in every if n not in ANALYTIC_ONLY]
    a, m = (plan(spec, str(BASE), 2, 2.0, 1, ('dob_adp',), plant) for plant in
            ('analytic', 'mujoco'))
    assert not any(o.startswith('plant.mujoco.') for j in a for o in j.overrides)
    assert not any(o.startswith('plant.slip.') for j in m for o in j.overrides)
    assert 'plant.mujoco.body_inertia=[3.0, 3.0]' in m[0].overrides     # plant_set
    assert {j.plant for j in a} == {'analytic'} and {j.plant for j in m} == {'mujoco'}
    # The draws both plants share are the same numbers (a stream per name).
    shared = set(names['analytic']) & set(names['mujoco'])
    assert {k: a[1].params[k] for k in shared} == {k: m[1].params[k] for k in shared}


def test_the_analytic_plan_is_that_of_a_file_without_plants(doc, spec):
    old = copy.deepcopy(doc)
    s = old['sweep']
    del s['plant_set']
    s['parameters'] = {k: {f: v for f, v in e.items() if f != 'plants'}
                       for k, e in s['parameters'].items() if k not in MUJOCO_ONLY}
    assert (plan(spec, str(BASE), 3, 2.0, 4, ('dob_adp', 'pid'))
            == plan(parse_spec(old), str(BASE), 3, 2.0, 4, ('dob_adp', 'pid')))


def test_a_mujoco_patch_draw_moves_both_edges_and_sets_its_mu(spec):
    mj = for_plant(spec, 'mujoco')
    sc = load_scenario(str(BASE))
    base = base_values(sc, [p.key for p in mj.params])
    drawn = draw(mj, 2, 4)
    values = {o.split('=', 1)[0]: json.loads(o.split('=', 1)[1])
              for o in overrides(mj, drawn, base)}
    dx, dy = drawn['mj_patch_shift_x'], drawn['mj_patch_shift_y']
    assert values['plant.mujoco.patches.rectangles'] == pytest.approx(
        [1.0 + dx, 3.0 + dx, -1.0 + dy, 1.0 + dy, drawn['patch_mu']])
    assert values['plant.mujoco.floor.mu'] == drawn['floor_mu']


@pytest.mark.parametrize('path, value, named', [
    (('sweep', 'parameters', 'floor_mu', 'plants'), ['gazebo'],
     'sweep.parameters.floor_mu.plants'),
    (('sweep', 'parameters', 'floor_mu', 'plants'), 'mujoco', 'sweep.parameters.floor_mu.plants'),
    (('sweep', 'parameters', 'patch_mu', 'index'), [4, 4], 'sweep.parameters.patch_mu.index'),
    (('sweep', 'parameters', 'patch_mu', 'index'), [], 'sweep.parameters.patch_mu.index'),
    (('sweep', 'plant_set', 'gazebo'), ['plant.robot.m_G=1.0'], 'sweep.plant_set.gazebo'),
    (('sweep', 'plant_set', 'mujoco'), ['plant.robot.m_G'], 'sweep.plant_set.mujoco'),
])
def test_a_bad_plant_entry_is_refused_naming_the_key(doc, path, value, named):
    with pytest.raises(ConfigError) as err:
        parse_spec(_bad(doc, path, value))
    assert str(err.value).startswith(named), str(err.value)


def test_a_draw_mujoco_refuses_is_caught_before_any_mujoco_run(doc):
    # Without plant_set's chassis inertia, I_G at its high end (4.0 x 1.3, plus the payload's
    # 0.5) is above 2.5 + 2.5: MuJoCo refuses it. The analytic plant has no such limit.
    spec = parse_spec(_bad(doc, ('sweep', 'plant_set'), KeyError))
    plan(spec, str(BASE), 1, 2.0, 1, ('dob_adp',), 'analytic')
    with pytest.raises(ConfigError) as err:
        plan(spec, str(BASE), 1, 2.0, 1, ('dob_adp',), 'mujoco')
    assert str(err.value).startswith('sweep.parameters.body_inertia: at 0.3: '
                                     'plant.mujoco.body_inertia'), str(err.value)
