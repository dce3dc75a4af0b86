"""
The robot description files agree with the model and the ROS contract (DESIGN 18).

description/urdf/wmr.urdf is parsed with xml.etree (no urdf_parser_py on the PyPI route) and
its links are lumped the way the planar model lumps them (DESIGN 2.1): total mass, and yaw
inertia about the vertical through M by the parallel-axis theorem, from every link's full
inertia tensor rotated into base_link. The figures it is compared with are the model's own,
``RobotParams`` as ``load_scenario`` builds it from config/wmr.yaml. The controllers file and
the RViz view are checked against the package's interface names.
"""
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from wmr_adp_control.config import load_scenario
from wmr_adp_control.interfaces import REFERENCE_PATH_TOPIC
from wmr_adp_control.tools.launch_params import resolve_description
from wmr_sim.interfaces import BASE_FRAME, COMMAND_TOPIC, ODOM_FRAME, ODOM_TOPIC, WHEEL_JOINTS
from wmr_sim.paramspec import load_ros_yaml, validate
from wmr_sim.plant_config import PLANT_SPECS
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = ROOT / 'description' / 'urdf' / 'wmr.urdf'
CONTROLLERS = ROOT / 'description' / 'config' / 'ros2_control.yaml'
RVIZ = ROOT / 'rviz' / 'wmr.rviz'
CONFIG = ROOT / 'config' / 'wmr.yaml'

# The model's caster is massless; the URDF's weighs 10 g so that every simulator takes the
# link. At 0.715 m ahead of M it adds 0.07 % to m and 0.11 % to I: the budget below bounds
# both, and every other link must match the model to rounding.
CASTERS = ('caster_link',)
CASTER_BUDGET = 2e-3            # relative, of m and of I
EXACT = 1e-12                   # relative, the links the model has
MASSLESS_FRAMES = {BASE_FRAME, 'base_footprint'}


def _floats(text):
    return [float(v) for v in text.split()]


def _rotation(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx      # URDF: fixed-axis roll, pitch, yaw


def _origin(el):
    """Return ``(R, p)`` of an element's <origin> (identity when absent)."""
    o = el.find('origin') if el is not None else None
    xyz = _floats(o.get('xyz', '0 0 0')) if o is not None else [0.0] * 3
    rpy = _floats(o.get('rpy', '0 0 0')) if o is not None else [0.0] * 3
    return _rotation(rpy), np.array(xyz)


@pytest.fixture(scope='module')
def robot_xml():
    return ET.parse(URDF).getroot()


@pytest.fixture(scope='module')
def scenario():
    return load_scenario(str(CONFIG))


@pytest.fixture(scope='module')
def model(scenario):
    """Return the plant's RobotParams (the true robot of config/wmr.yaml, no payload)."""
    plant = scenario.sections['plant']
    assert plant.get('payload.mass', 0.0) == 0.0 and plant.get('payload.inertia', 0.0) == 0.0
    return scenario.plant.params.robot


@pytest.fixture(scope='module')
def plant_values():
    return validate(load_ros_yaml(str(CONFIG))['plant'], PLANT_SPECS, 'plant')


@pytest.fixture(scope='module')
def links(robot_xml):
    """Return ``{link: (R, p)}``, each link's frame in base_link, and the link elements."""
    joints = {j.find('child').get('link'): j for j in robot_xml.findall('joint')}
    elements = {link.get('name'): link for link in robot_xml.findall('link')}
    poses = {}

    def pose(name):
        if name not in poses:
            if name not in joints:
                poses[name] = (np.eye(3), np.zeros(3))
            else:
                j = joints[name]
                rp, pp = pose(j.find('parent').get('link'))
                rj, pj = _origin(j)
                poses[name] = (rp @ rj, pp + rp @ pj)
        return poses[name]

    return {name: pose(name) for name in elements}, elements


def _inertial(link_el, frame):
    """Return ``(mass, centre of mass in base_link, inertia tensor about it in base_link)``."""
    inertial = link_el.find('inertial')
    r_link, p_link = frame
    r_in, p_in = _origin(inertial)
    i = inertial.find('inertia')
    g = {k: float(i.get(k)) for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
    tensor = np.array([[g['ixx'], g['ixy'], g['ixz']], [g['ixy'], g['iyy'], g['iyz']],
                       [g['ixz'], g['iyz'], g['izz']]])
    rot = r_link @ r_in
    return (float(inertial.find('mass').get('value')), p_link + r_link @ p_in,
            rot @ tensor @ rot.T)


def _lumped(links, names):
    """Return the planar figures of ``names``: mass, yaw inertia about M, centre of mass."""
    frames, elements = links
    mass, yaw, moment = 0.0, 0.0, np.zeros(3)
    for name in names:
        m, c, tensor = _inertial(elements[name], frames[name])
        mass += m
        yaw += tensor[2, 2] + m * (c[0]**2 + c[1]**2)     # parallel axis, vertical through M
        moment += m * c
    return mass, yaw, moment / mass


def _joint(robot_xml, name):
    found = [j for j in robot_xml.findall('joint') if j.get('name') == name]
    assert len(found) == 1, name
    return found[0]


# --- the tree and the inertials ------------------------------------------------------------

def test_the_tree_has_base_link_at_its_root(robot_xml):
    links = {link.get('name') for link in robot_xml.findall('link')}
    children = [j.find('child').get('link') for j in robot_xml.findall('joint')]
    assert len(children) == len(set(children)) == len(links) - 1
    assert links - set(children) == {BASE_FRAME}
    assert all(j.find('parent').get('link') in links for j in robot_xml.findall('joint'))


def test_every_link_has_a_physical_inertial_or_is_a_bare_frame(robot_xml):
    for link in robot_xml.findall('link'):
        name = link.get('name')
        inertial = link.find('inertial')
        if name in MASSLESS_FRAMES:
            # Frames only: no mass, nothing to collide or draw.
            assert inertial is None and not list(link), name
            continue
        assert inertial is not None, f'{name} has no inertial'
        assert float(inertial.find('mass').get('value')) > 0.0, name
        _, _, tensor = _inertial(link, (np.eye(3), np.zeros(3)))
        moments = np.linalg.eigvalsh(tensor)
        assert moments.min() > 0.0, name
        # A real body: each principal moment at most the sum of the other two.
        for k in range(3):
            assert moments[k] <= moments.sum() - moments[k] + EXACT * moments.max(), name


def test_lumped_mass_and_yaw_inertia_are_the_models(links, model):
    names = [n for n in links[1] if n not in MASSLESS_FRAMES]
    modelled = [n for n in names if n not in CASTERS]
    mass, yaw, com = _lumped(links, modelled)
    assert mass == pytest.approx(model.m, rel=EXACT)            # m_G + 2 m_W = 14 kg
    assert yaw == pytest.approx(model.I, rel=EXACT)             # 4.86 kg m^2 about M
    # The model's r_cm = (m_G a / m, 0) (DESIGN 2.3).
    assert com[:2] == pytest.approx([model.m_G * model.a / model.m, 0.0], abs=EXACT)
    total_mass, total_yaw, _ = _lumped(links, names)
    assert total_mass > mass and total_yaw > yaw                # the caster is there
    assert total_mass == pytest.approx(model.m, rel=CASTER_BUDGET)
    assert total_yaw == pytest.approx(model.I, rel=CASTER_BUDGET)


def test_the_body_is_table_1s(links, model):
    frames, elements = links
    m, c, tensor = _inertial(elements['chassis_link'], frames['chassis_link'])
    assert m == pytest.approx(model.m_G, rel=EXACT)
    assert c[:2] == pytest.approx([model.a, 0.0], abs=EXACT)     # G a ahead of M
    assert tensor[2, 2] == pytest.approx(model.I_G, rel=EXACT)  # about the vertical through G


# --- the wheels -------------------------------------------------------------------------------

def test_the_moving_joints_are_the_wheel_joints(robot_xml):
    moving = [j.get('name') for j in robot_xml.findall('joint') if j.get('type') != 'fixed']
    assert sorted(moving) == sorted(WHEEL_JOINTS)
    for name in WHEEL_JOINTS:
        joint = _joint(robot_xml, name)
        assert joint.get('type') == 'continuous'
        assert joint.find('parent').get('link') == BASE_FRAME


@pytest.mark.parametrize('name,side', [(WHEEL_JOINTS[0], -1.0), (WHEEL_JOINTS[1], 1.0)])
def test_a_wheel_is_table_1s(robot_xml, links, model, name, side):
    frames, elements = links
    joint = _joint(robot_xml, name)
    child = joint.find('child').get('link')
    rot, pos = frames[child]
    axis = rot @ np.array(_floats(joint.find('axis').get('xyz')))
    # Along +y of base_link: a positive speed rolls forward (s_i = r w_i, DESIGN 2.2).
    assert axis == pytest.approx([0.0, 1.0, 0.0], abs=EXACT)
    # On the axle through M: the right wheel at y = -b, the left at +b (DESIGN 2.2).
    assert pos == pytest.approx([0.0, side * model.b, 0.0], abs=EXACT)
    m, c, tensor = _inertial(elements[child], frames[child])
    assert m == pytest.approx(model.m_W, rel=EXACT)
    assert c == pytest.approx(pos, abs=EXACT)                   # the centre of mass on the axle
    assert axis @ tensor @ axis == pytest.approx(model.I_W, rel=EXACT)   # spin
    assert tensor[2, 2] == pytest.approx(model.I_D, rel=EXACT)          # about the vertical
    for kind in ('collision', 'visual'):
        el = elements[child].find(kind)
        cylinder = el.find('geometry/cylinder')
        assert float(cylinder.get('radius')) == pytest.approx(model.r, rel=EXACT), kind
        r_geom, _ = _origin(el)
        # A URDF cylinder's axis is its z: turned onto the spin axis.
        assert abs((rot @ r_geom @ np.array([0.0, 0.0, 1.0])) @ axis) == pytest.approx(1.0)


def test_the_wheels_have_the_actuator_limit_and_no_joint_friction(robot_xml, plant_values):
    for name in WHEEL_JOINTS:
        joint = _joint(robot_xml, name)
        assert float(joint.find('limit').get('effort')) == plant_values['max_effort']
        dynamics = joint.find('dynamics')
        assert float(dynamics.get('damping')) == 0.0 and float(dynamics.get('friction')) == 0.0


# --- the caster and the floor -----------------------------------------------------------------

def test_the_wheels_and_the_caster_stand_on_the_footprint(links, model):
    frames, elements = links
    floor = frames['base_footprint'][1][2]
    for name in (*(j.replace('_joint', '_link') for j in WHEEL_JOINTS), *CASTERS):
        el = elements[name].find('collision/geometry')
        radius = float((el.find('cylinder') if name not in CASTERS
                        else el.find('sphere')).get('radius'))
        assert frames[name][1][2] - radius == pytest.approx(floor, abs=EXACT), name
    assert frames['base_footprint'][1][:2] == pytest.approx([0.0, 0.0], abs=EXACT)
    assert floor == pytest.approx(-model.r, abs=EXACT)


def test_the_caster_carries_what_the_traction_model_leaves_to_it(
        robot_xml, links, plant_values):
    # Statics about the axle line (the wheels' contacts carry no moment about it): the caster
    # carries sum(m_i x_i) / x_c of the weight; the traction model leaves it
    # 1 - drive_load_fraction (DESIGN 2.6). 1e-3: x_c is rounded to the millimetre.
    frames, elements = links
    names = [n for n in elements if n not in MASSLESS_FRAMES]
    masses = [_inertial(elements[n], frames[n])[:2] for n in names]
    moment = sum(m * c[0] for m, c in masses)
    weight = sum(m for m, _ in masses)
    (caster,) = CASTERS
    share = moment / frames[caster][1][0] / weight
    assert share == pytest.approx(1.0 - plant_values['traction.drive_load_fraction'], abs=1e-3)
    joint = [j for j in robot_xml.findall('joint') if j.find('child').get('link') == caster]
    assert joint[0].get('type') == 'fixed'


def test_gazebo_friction_frictionless_caster_and_the_tyres_mu(robot_xml, plant_values):
    mu = {g.get('reference'): (float(g.find('mu1').text), float(g.find('mu2').text))
          for g in robot_xml.findall('gazebo') if g.get('reference')}
    assert mu[CASTERS[0]] == (0.0, 0.0)
    for joint in WHEEL_JOINTS:
        assert mu[joint.replace('_joint', '_link')] == (plant_values['traction.mu'],) * 2


# --- ros2_control -----------------------------------------------------------------------------

def test_ros2_control_commands_effort_only_and_reads_position_and_velocity(
        robot_xml, plant_values):
    (system,) = robot_xml.findall('ros2_control')
    assert system.get('type') == 'system'
    assert system.find('hardware/plugin').text.strip() == 'gz_ros2_control/GazeboSimSystem'
    joints = system.findall('joint')
    assert [j.get('name') for j in joints] == list(WHEEL_JOINTS)
    limit = plant_values['max_effort']
    for j in joints:
        commands = j.findall('command_interface')
        assert [c.get('name') for c in commands] == ['effort']
        params = {p.get('name'): float(p.text) for p in commands[0].findall('param')}
        assert params == {'min': -limit, 'max': limit}
        assert sorted(s.get('name') for s in j.findall('state_interface')) == ['position',
                                                                               'velocity']


def test_the_gz_plugins_point_at_the_controllers_and_publish_odom(robot_xml):
    plugins = {p.get('filename'): p for g in robot_xml.findall('gazebo')
               for p in g.findall('plugin')}
    control = plugins['gz_ros2_control-system']
    assert control.get('name') == 'gz_ros2_control::GazeboSimROS2ControlPlugin'
    # The share directory mirrors the source tree: resolved with the source root, the path
    # must be the controllers file.
    path = resolve_description(control.find('parameters').text.strip(), str(ROOT))
    assert pathlib.Path(path).resolve() == CONTROLLERS.resolve()
    odom = plugins['gz-sim-odometry-publisher-system']
    assert odom.find('odom_frame').text == ODOM_FRAME
    assert odom.find('robot_base_frame').text == BASE_FRAME
    assert odom.find('odom_topic').text == ODOM_TOPIC
    assert odom.find('dimensions').text == '2'


def test_the_urdf_needs_no_xacro(robot_xml):
    text = ET.tostring(robot_xml, encoding='unicode')      # comments dropped
    assert 'xacro' not in text
    # One substitution only, resolved by the launch files (DESIGN 18).
    assert text.count('$(') == 1 and '$(find wmr_adp_control)' in text


def test_the_controllers_file_drives_the_urdfs_joints_in_command_order(robot_xml, scenario):
    doc = yaml.safe_load(CONTROLLERS.read_text(encoding='utf-8'))
    cm = doc['controller_manager']['ros__parameters']
    controller = COMMAND_TOPIC.split('/')[0]          # the command topic is <controller>/commands
    assert controller == 'wheel_effort_controller'
    assert cm[controller]['type'] == 'effort_controllers/JointGroupEffortController'
    assert cm['joint_state_broadcaster']['type'] == 'joint_state_broadcaster/JointStateBroadcaster'
    # The command's order is the controller's wheels.command_joints (DESIGN 17.1): the
    # effort controller's joints must be those, and the URDF's wheels.
    wheels = scenario.controller.wheels
    assert doc[controller]['ros__parameters']['joints'] == list(wheels.command_joints)
    assert sorted(wheels.by_name) == sorted(WHEEL_JOINTS)
    assert [j.get('name') for j in robot_xml.find('ros2_control').findall('joint')] == list(
        WHEEL_JOINTS)
    # Every command the controller sends is applied at the next update.
    rate = scenario.controller.params.rate_hz
    assert cm['update_rate'] >= rate and cm['update_rate'] % rate == 0


def test_the_nominal_model_is_the_plants(scenario, model):
    # The URDF is checked against plant.robot; in config/wmr.yaml the controller's nominal
    # model is the same robot, so the URDF is both.
    assert scenario.controller.params.tracking.nominal == model


# --- RViz -------------------------------------------------------------------------------------

def test_the_rviz_view_shows_the_packages_topics_in_odom():
    doc = yaml.safe_load(RVIZ.read_text(encoding='utf-8'))
    manager = doc['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == ODOM_FRAME
    displays = {d['Class']: d for d in manager['Displays']}
    assert {'rviz_default_plugins/RobotModel', 'rviz_default_plugins/Odometry',
            'rviz_default_plugins/Path', 'rviz_default_plugins/TF'} <= set(displays)
    model = displays['rviz_default_plugins/RobotModel']
    assert model['Description Source'] == 'Topic'
    assert model['Description Topic']['Value'] == 'robot_description'
    # robot_state_publisher latches robot_description; the trajectory latches the path
    # (DESIGN 8.2): only a transient-local reader gets them after they were sent.
    assert model['Description Topic']['Durability Policy'] == 'Transient Local'
    assert displays['rviz_default_plugins/Odometry']['Topic']['Value'] == ODOM_TOPIC
    path = displays['rviz_default_plugins/Path']['Topic']
    assert path['Value'] == REFERENCE_PATH_TOPIC
    assert path['Durability Policy'] == 'Transient Local'
    assert all(d['Enabled'] for d in displays.values())
