"""The MuJoCo model: UR5e DH kinematics, masses, task tools and fixtures where ``[task]`` puts them."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hrc_cli.drivers.sim.model import (
    DH_A,
    DH_ALPHA,
    DH_D,
    LINK_MASS,
    TASKS,
    grip_offset,
    groove_walls,
    load_model,
    slot_walls,
    task_from_profile,
)
from hrc_cli.errors import InputError, ProfileError
from hrc_cli.io.profiles import load_profile


@pytest.fixture(scope="module")
def profile():
    return load_profile()


def _forward(sm, q):
    d = mujoco.MjData(sm.model)
    d.qpos[:] = q
    mujoco.mj_forward(sm.model, d)
    return d


def _dh_flange(q):
    """Standard DH product T = prod Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), written independently."""
    t = np.eye(4)
    for qi, d, a, al in zip(q, DH_D, DH_A, DH_ALPHA, strict=True):
        cq, sq, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
        t = t @ np.array([[cq, -sq * ca, sq * sa, a * cq], [sq, cq * ca, -cq * sa, a * sq], [0, sa, ca, d], [0, 0, 0, 1]])
    return t


def test_flange_matches_ur_dh_table(profile):
    sm = load_model(profile, "curtain-wall")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 6)
        d = _forward(sm, q)
        t = _dh_flange(q)
        fl = sm.site["flange"]
        np.testing.assert_allclose(d.site_xpos[fl], t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site_xmat[fl].reshape(3, 3), t[:3, :3], atol=1e-9)


def test_zero_pose_reach_is_ur5e(profile):
    # UR5e stretched out (q = 0): flange at x = a2 + a3, y = -(d4 + d6), z = d1 - d5 (UR's DH table).
    sm = load_model(profile, "curtain-wall")
    d = _forward(sm, np.zeros(6))
    np.testing.assert_allclose(d.site_xpos[sm.site["flange"]], [-0.8172, -0.2329, 0.0628], atol=1e-9)


def test_link_masses_limits_and_tool_masses(profile):
    for task, tool_mass in (("curtain-wall", 5.0), ("rod", 2.4), ("slots", 0.2)):
        sm = load_model(profile, task)
        m = sm.model
        links = [m.body(f"link{i + 1}").mass[0] for i in range(6)]
        np.testing.assert_allclose(links, LINK_MASS)
        assert m.body("object").mass[0] == pytest.approx(tool_mass)
        assert m.body("handle").mass[0] == pytest.approx(0.1)
        np.testing.assert_allclose(m.jnt_range[2], [-math.pi, math.pi])
        np.testing.assert_allclose(m.jnt_range[[0, 1, 3, 4, 5]], [[-2 * math.pi, 2 * math.pi]] * 5)
        assert m.opt.timestep == pytest.approx(0.001)
        assert m.opt.gravity[2] == pytest.approx(-9.81)


@pytest.mark.parametrize("task", TASKS)
def test_home_puts_the_tool_at_the_task_start(profile, task):
    sm = load_model(profile, task)
    d = _forward(sm, sm.home_q)
    np.testing.assert_allclose(d.site_xpos[sm.site["tool"]], sm.task.start_pos, atol=1e-6)
    # tool pointing down: flange z axis along -z of the base
    np.testing.assert_allclose(d.site_xmat[sm.site["flange"]].reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-6)
    # elbow up: the elbow joint is above the shoulder
    assert d.xpos[3][2] > d.xpos[2][2]


@pytest.mark.parametrize("task", TASKS)
def test_site_offsets_match_the_compiled_model(profile, task):
    """grip_offset (the TCP plan -> hand plan offset of [scenario] frame = "tcp") is the model's geometry."""
    sm = load_model(profile, task)
    d = _forward(sm, sm.home_q)
    rot = d.site_xmat[sm.site["flange"]].reshape(3, 3)
    for site in ("flange", "tool", "handle"):
        np.testing.assert_allclose(d.site_xmat[sm.site[site]].reshape(3, 3), rot, atol=1e-12)  # one frame orientation
        local = rot.T @ (d.site_xpos[sm.site["handle"]] - d.site_xpos[sm.site[site]])
        np.testing.assert_allclose(grip_offset(sm.task, site), local, atol=1e-9)
    np.testing.assert_allclose(grip_offset(sm.task), grip_offset(sm.task, sm.task.tcp))


def test_tcp_default_depends_on_the_task(profile):
    """The curtain wall reports the plate centre (seed 000's coordinates); rod and slots the grip point."""
    assert {t: task_from_profile(profile, t).tcp for t in TASKS} == {"curtain-wall": "tool", "rod": "handle", "slots": "handle"}


def test_curtain_wall_plate_and_handle(profile):
    sm = load_model(profile, "curtain-wall")
    m = sm.model
    d = _forward(sm, sm.home_q)
    plate = next(i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body("object").id and m.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX)
    np.testing.assert_allclose(2 * m.geom_size[plate][:2], [0.8, 0.8])
    # the handle (and the F/T site) is on the far edge, 0.4 m from the plate centre along +x
    tool, ft, handle = (d.site_xpos[sm.site[k]] for k in ("tool", "ft", "handle"))
    np.testing.assert_allclose(ft - tool, [0.4, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(handle - ft, [0.06, 0.0, 0.0], atol=1e-7)
    # sensors: 3-D force + 3-D torque on the ft site of the handle body, child of the plate
    assert m.nsensordata == 6
    assert m.body_parentid[sm.handle_body] == m.body("object").id
    assert m.site_bodyid[sm.site["ft"]] == sm.handle_body


def _geom(m, name):
    g = m.geom(name)
    return np.array(g.pos), np.array(g.size)


def test_rod_grooves_and_obstacle_follow_the_profile(profile, tmp_path: Path):
    child = tmp_path / "moved.toml"
    child.write_text(
        f'extends = "{profile.path}"\n[task]\nname = "rod"\ngroove_start = [0.7, -0.4, 0.12]\n'
        "groove_end = [0.72, 0.38, 0.11]\nobstacle_center = [0.7, 0.0, 0.1]\nobstacle_size = [0.4, 0.06, 0.24]\n"
    )
    p = load_profile(child)
    sm = load_model(p)
    m = sm.model
    task = sm.task
    assert task.name == "rod"
    r = task.f("rod_diameter") / 2
    for tag, centre in (("groove_start", [0.7, -0.4, 0.12]), ("groove_end", [0.72, 0.38, 0.11])):
        want = groove_walls(task, np.array(centre), r)
        for k, (c, h) in enumerate(want):
            pos, size = _geom(m, f"{tag}_{k}")
            np.testing.assert_allclose(pos, c, atol=1e-9)
            np.testing.assert_allclose(size, h, atol=1e-9)
        floor_pos, floor_size = _geom(m, f"{tag}_0")
        assert floor_pos[2] + floor_size[2] == pytest.approx(centre[2] - r)  # the rod's axis sits at centre
        w1, _ = _geom(m, f"{tag}_1")
        w2, _ = _geom(m, f"{tag}_2")
        gap = abs(w2[1] - w1[1]) - 0.01  # wall centres minus one wall thickness
        assert gap == pytest.approx(2 * r + task.f("groove_clearance"))
    pos, size = _geom(m, "obstacle")
    np.testing.assert_allclose(pos, [0.7, 0.0, 0.1])
    np.testing.assert_allclose(2 * size, [0.4, 0.06, 0.24])
    # home: the rod centre in the start groove
    d = _forward(sm, sm.home_q)
    np.testing.assert_allclose(d.site_xpos[sm.site["tool"]], [0.7, -0.4, 0.12], atol=1e-6)
    # only the rod collides, and only with fixtures
    rod = next(i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body("object").id)
    assert m.geom_contype[rod] == 1 and m.geom_conaffinity[rod] == 0
    arm_geoms = [i for i in range(m.ngeom) if m.geom_bodyid[i] in range(1, 7)]
    assert all(m.geom_contype[i] == 0 and m.geom_conaffinity[i] == 0 for i in arm_geoms)


def test_slots_table_and_pockets_follow_the_profile(profile):
    sm = load_model(profile, "slots")
    m, task = sm.model, sm.task
    slots = task.v("slots")
    assert slots.shape == (4, 3)
    pr = task.f("part_diameter") / 2
    for i, slot in enumerate(slots):
        walls = slot_walls(task, slot, pr)
        for k, (c, h) in enumerate(walls):
            pos, size = _geom(m, f"slot{i + 1}_{k}")
            np.testing.assert_allclose(pos, c, atol=1e-9)
            np.testing.assert_allclose(size, h, atol=1e-9)
        # pocket centred on the slot, floor at the slot's height, play = slot_clearance
        xs = [_geom(m, f"slot{i + 1}_{k}")[0][0] for k in (0, 1)]
        assert np.mean(xs) == pytest.approx(slot[0])
        assert abs(xs[0] - xs[1]) - 0.01 == pytest.approx(2 * pr + task.f("slot_clearance"))
        assert _geom(m, f"slot{i + 1}_0")[0][2] - _geom(m, f"slot{i + 1}_0")[1][2] == pytest.approx(slot[2])
    tpos, tsize = _geom(m, "table")
    assert tpos[2] + tsize[2] == pytest.approx(task.f("table_height"))
    d = _forward(sm, sm.home_q)
    # the person guides the part itself: grip point = the part's reference point
    np.testing.assert_allclose(d.site_xpos[sm.site["handle"]], d.site_xpos[sm.site["tool"]], atol=1e-9)


def test_bad_task_values_name_the_key(profile, tmp_path: Path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'extends = "{profile.path}"\n[task]\nname = "table-tennis"\n')
    with pytest.raises(ProfileError, match=r"\[task\]\.name"):
        task_from_profile(load_profile(bad))
    bad.write_text(f'extends = "{profile.path}"\n[task]\ngroove_start = [0.7, 0.1]\n')
    with pytest.raises(ProfileError, match=r"\[task\]\.groove_start"):
        task_from_profile(load_profile(bad))
    bad.write_text(f'extends = "{profile.path}"\n[task]\npanel_start = [3.0, 0.0, 0.3]\n')
    with pytest.raises(InputError, match="out of the arm's reach"):
        load_model(load_profile(bad))
