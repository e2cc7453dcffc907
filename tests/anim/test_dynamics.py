"""§5 reference-surface dynamics (tsvpov.anim.dynamics): the boundary curves swing, lag and settle."""

import numpy as np
import pytest

from tsvpov.anim.dynamics import Dynamics, Simulation
from tsvpov.geometry.head import default_head, inside
from tsvpov.geometry.pose import Pose


def sheet(out=(0.0, 0.0, 1.0), points=5, root_y=1.0):
    """One patch: a root curve across x at height ``root_y``, the sides running ``out``."""
    s = np.linspace(-0.5, 0.5, points)
    u1 = np.stack([s, np.full(points, root_y), np.zeros(points)], axis=1)
    t = np.linspace(0.0, 1.0, points)[:, None]
    out = np.asarray(out, dtype=np.float64)
    v1, v2 = u1[0] + t * out, u1[-1] + t * out
    return {"u1": u1, "u2": u1 + out, "v1": v1, "v2": v2}


@pytest.mark.slow
def test_a_released_patch_falls_and_comes_to_rest_hanging():
    rest = sheet()
    sim = Simulation(Dynamics(stiffness=0.0, damping=2.0), [rest], fps=24, meters_per_unit=1.0)
    energy = []
    for _ in range(24 * 12):
        sim.step([rest])
        energy.append(sim.kinetic_energy())
    tips = sim.curves()[0]["u2"]
    # straight down from the root, its length kept
    np.testing.assert_allclose(tips[:, 1], 0.0, atol=0.02)
    np.testing.assert_allclose(tips[:, 2], 0.0, atol=0.05)
    np.testing.assert_allclose(sim.curves()[0]["u1"], rest["u1"])
    assert max(energy) > 1.0 and energy[-1] < 1e-6


def turn(frame, stop=12, degrees=40.0):
    return Pose.from_angles([0.0, degrees * min(frame, stop) / stop, 0.0], center=[0.0, 0.0, 0.0])


def posed(curves, pose):
    return {c: pose.points(p) for c, p in curves.items()}


@pytest.mark.slow
def test_during_a_turn_the_tips_lag_the_roots_then_overshoot_and_settle():
    rest = sheet(out=(0.0, -1.0, 0.4), root_y=1.2)
    dyn = Dynamics(gravity=(0.0, 0.0, 0.0), stiffness=60.0, damping=3.0)
    sim = Simulation(dyn, [rest], fps=24, meters_per_unit=1.0)

    def angle(p):  # about the y axis, in degrees
        return np.degrees(np.arctan2(p[..., 0], p[..., 2]))

    lag, total, kinetic = [], [], []
    for frame in range(1, 97):
        driven = posed(rest, turn(frame))
        sim.step([driven])
        now = sim.curves()[0]
        lag.append(angle(driven["u2"][2]) - angle(now["u2"][2]))
        # the energy of the motion: kinetic, and the springs' towards the driven shape
        x, target = sim.x[sim.free], sim._gather([driven])[sim.free]
        kinetic.append(sim.kinetic_energy())
        total.append(sim.kinetic_energy() + 0.5 * dyn.stiffness * np.sum(sim.grip[sim.free, None] * (x - target) ** 2))
    lag = np.array(lag)
    assert np.all(lag[2:12] > 0.5)  # turning: the tips trail behind
    assert lag[12:30].min() < -0.5  # stopped: they swing past, then come back
    assert abs(lag[-1]) < 0.2 < abs(lag[30:40]).max()  # and settle
    # after the head stops, the motion's energy only falls, as the damping predicts: the
    # velocity loses exp(-damping · h) a substep, and the energy is kinetic half the time,
    # so it falls as exp(-damping · t)
    after = np.array(total[14:])
    assert np.all(np.diff(after) <= 0.0)
    predicted = np.exp(-dyn.damping * (len(after) - 1) / 24)
    assert 0.5 < (after[-1] / after[0]) / predicted < 2.0
    # the kinetic energy's swings shrink: each second's peak below the one before
    peaks = np.array(kinetic[14:14 + 72]).reshape(3, 24).max(axis=1)
    assert np.all(np.diff(peaks) < 0)


@pytest.mark.slow
def test_no_control_point_ends_inside_the_head_and_runs_are_byte_identical():
    head = default_head()
    # a patch over the crown that gravity pulls into the skull
    rest = sheet(out=(0.0, 0.0, -1.2), root_y=1.05)
    runs = []
    for _ in range(2):
        sim = Simulation(Dynamics(stiffness=0.0), [rest], fps=24, meters_per_unit=0.1)
        frames = []
        for frame in range(1, 25):
            pose = turn(frame, degrees=20.0)
            sim.step([posed(rest, pose)], head=head.posed(pose))
            points = np.concatenate(list(sim.curves()[0].values()))
            free = sim.x[sim.free]
            assert not inside(head.posed(pose), free).any(), frame
            frames.append(points.tobytes())
        runs.append(frames)
    assert runs[0] == runs[1]


def test_pinned_points_stay_where_they_are_driven_even_inside_the_head():
    head = default_head()
    rest = sheet(out=(0.0, 0.0, -1.2), root_y=0.95)  # its root curve dips into the skull
    assert inside(head, rest["u1"]).any()
    chains = rest["u1"][1:4, None, :] + np.linspace(0.0, 1.0, 5)[None, :, None] * np.array([0.0, -0.8, 0.3])
    for hairs in (None, [chains]):
        sim = Simulation(Dynamics(), [rest], fps=24, meters_per_unit=0.1, chains=hairs)
        for _ in range(3):
            sim.step([rest], head=head, chains=hairs)
        np.testing.assert_array_equal(sim.curves()[0]["u1"], rest["u1"])
        if hairs is not None:
            np.testing.assert_array_equal(sim.chains()[0][:, 0], chains[:, 0])
            assert not inside(head, sim.chains()[0][:, 1:]).any()


def test_neighbouring_patches_stay_joined_and_a_style_at_rest_stays_put():
    left = sheet(out=(0.0, -1.0, 0.3))
    right = {c: p + [1.0, 0.0, 0.0] for c, p in left.items()}
    right["v1"] = left["v2"].copy()  # the shared edge
    sim = Simulation(Dynamics(), [left, right], fps=24, meters_per_unit=0.1)
    assert len(sim.x) == 2 * (5 + 5 + 3 + 3) - 5  # the shared edge's points once
    for frame in range(1, 25):  # gravity, springs: a style at rest does not move
        sim.step([left, right])
    np.testing.assert_allclose(sim.curves()[0]["u2"], left["u2"], atol=1e-9)
    for frame in range(1, 25):  # a turn: both move, joined
        pose = turn(frame)
        sim.step([posed(left, pose), posed(right, pose)], rotation=pose.rotation)
        a, b = sim.curves()
        np.testing.assert_array_equal(a["v2"], b["v1"])
    assert np.abs(a["u2"] - posed(left, turn(24))["u2"]).max() > 1e-3
    # a tilt forwards: the hair droops towards the new down
    tilt = Pose.from_angles([30.0, 0.0, 0.0], center=[0.0, 0.0, 0.0])
    sim = Simulation(Dynamics(damping=6.0, stiffness=400.0), [left], fps=24, meters_per_unit=0.1)
    for frame in range(1, 73):
        sim.step([posed(left, tilt)], rotation=tilt.rotation)
    def from_down(curves):  # the angle of each strand (root to tip) from the world's down
        d = curves["u2"] - curves["u1"]
        return np.degrees(np.arccos(-d[:, 1] / np.linalg.norm(d, axis=1)))

    styled, now = from_down(posed(left, tilt)), from_down(sim.curves()[0])
    assert np.all(now < styled - 3.0)


@pytest.mark.slow
def test_the_swing_scene_lags_overshoots_and_settles(scenes):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation

    anim = load_animation(scenes / "swing.toml")
    assert anim.dynamics is not None and anim.dynamics.damping == 4.0
    interpolator = Interpolator(anim)

    def angle(p):
        return np.degrees(np.arctan2(p[..., 0], p[..., 2]))

    lag, kinetic, head = [], [], default_head()
    for number in range(anim.first, anim.last + 1):
        simulated = interpolator.simulated(number)
        kinetic.append(interpolator._sim[0].kinetic_energy())
        *_, pose, driven = interpolator._driven(number)
        points = np.concatenate([np.concatenate(list(c.values())) for c in simulated])
        assert not inside(head.posed(pose), points).any(), number  # no control point in the head
        turn = [(angle(d["u2"]) - angle(s["u2"]) + 180.0) % 360.0 - 180.0 for d, s in zip(driven, simulated)]
        lag.append(np.mean(np.concatenate(turn)))
        # the frame's surfaces are the simulated curves, the root curves on the posed head
        style = interpolator.style(number)[2]
        np.testing.assert_array_equal(style.patches[0].shell.surface.u2.points, simulated[0]["u2"])
        np.testing.assert_allclose(simulated[0]["u1"], driven[0]["u1"])
    lag = np.array(lag)
    assert lag[:5].max() == 0.0  # before the turn nothing moves
    assert lag[7:13].min() > 2.0  # turning (frames 6-14): the hair trails
    assert lag[13:25].min() < -2.0  # stopped: it swings past
    assert np.abs(lag[-12:]).max() < 0.06 * np.abs(lag).max()  # and settles: the last half second
    # the tips' motion decays: the kinetic energy is zero twice a swing, so its peaks, half a
    # second at a time from frame 25 on, fall each time, as exp(-damping · t) within a factor 2
    peaks = np.array(kinetic[24:72]).reshape(4, 12).max(axis=1)
    falls = peaks[1:] / peaks[:-1] / np.exp(-anim.dynamics.damping * 0.5)
    assert np.all((0.5 < falls) & (falls < 2.0)), falls


@pytest.mark.slow
def test_checkpoints_resume_the_simulation_and_are_the_same_bytes(scenes, tmp_path, monkeypatch):
    from tsvpov.anim.interpolate import CHECKPOINT_NAME, Interpolator, UntrustedCheckpoint
    from tsvpov.anim.keys import load_animation

    anim = load_animation(scenes / "swing.toml")
    first, second = tmp_path / "a", tmp_path / "b"
    for folder in (first, second):
        Interpolator(anim, checkpoints=folder).simulated(20)
    names = sorted(p.name for p in (first / "dynamics").iterdir())
    assert names == [CHECKPOINT_NAME.format(f).split("/")[1] for f in range(2, 21)]
    assert all((first / "dynamics" / n).read_bytes() == (second / "dynamics" / n).read_bytes() for n in names)
    expected = Interpolator(anim).simulated(22)

    steps = []
    real = Simulation.step
    monkeypatch.setattr(Simulation, "step", lambda self, *a, **k: (steps.append(1), real(self, *a, **k)))
    # frames missing at the end: from the last checkpoint, not from frame 1
    resumed = Interpolator(anim, checkpoints=first).simulated(22)
    assert len(steps) == 2
    for a, b in zip(resumed, expected):
        for c in a:
            np.testing.assert_array_equal(a[c], b[c])
    # another animation file (here: other damping) does not take this one's states
    steps.clear()
    other = load_animation(scenes / "swing.toml")
    other = type(other)(other.source, other.text + "\n# changed\n", other.seed, other.fps, other.keys,
                        other.poses, other.dynamics)
    Interpolator(other, checkpoints=first).simulated(5)
    assert len(steps) == 4
    # a damaged checkpoint is not one tsvpov wrote: refused, not passed over
    # (tests/promises/test_hostile_checkpoints.py has the rest)
    (first / "dynamics" / CHECKPOINT_NAME.format(22).split("/")[1]).write_bytes(b"not a zip")
    with pytest.raises(UntrustedCheckpoint, match="state_0022.npz: the dynamics checkpoint is not one tsvpov"):
        Interpolator(anim, checkpoints=first).simulated(22)


def test_bad_dynamics_tables_are_refused(tmp_path, scenes):
    import shutil

    from tsvpov.anim.keys import load_animation
    from tsvpov.util.errors import HairstyleError

    shutil.copy(scenes / "bob.toml", tmp_path / "bob.toml")
    base = (scenes / "swing.toml").read_text().split("\n[dynamics]\n")[0] + "\n"
    for table, key, words in [("damping = -1", "dynamics.damping", ">= 0"),
                              ("stretch = 2", "dynamics.stretch", "<= 1"),
                              ("substeps = 0", "dynamics.substeps", ">= 1"),
                              ("gravity = [0, -9.81]", "dynamics.gravity", "3"),
                              ("wind = 3", "dynamics.wind", "")]:
        path = tmp_path / "anim.toml"
        path.write_text(base + "[dynamics]\n" + table + "\n")
        try:
            load_animation(path)
        except HairstyleError as e:
            assert e.key == key and words in str(e), (table, e.key, str(e))
        else:
            raise AssertionError(f"{table} was accepted")


@pytest.mark.slow
def test_the_swing_scenes_strands_stay_out_of_the_head(scenes):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation
    from tsvpov.model.build import build_from_particles

    anim = load_animation(scenes / "swing.toml")
    interpolator = Interpolator(anim)
    head = default_head()
    for number in (10, 17):  # turning; swinging past
        frame = interpolator.frame(number)
        posed = head.posed(frame.pose)
        groom = build_from_particles(frame.style, list(frame.particles), head=posed)
        assert not inside(posed, groom.points).any(), number


@pytest.mark.slow
def test_free_hairs_are_extra_uncombed_strands_without_the_tsv_shadow(free_swing, scenes):
    from tsvpov.anim.keys import load_animation
    from tsvpov.model.build import build

    style = load_animation(free_swing()).keys[0].hairstyle
    plain = build(load_animation(scenes / "swing.toml").keys[0].hairstyle)
    groom = build(style)
    patches = len(style.patches)
    assert groom.n_strands == plain.n_strands + 12 * patches and groom.free.sum() == 12 * patches
    tsv = ~groom.free
    np.testing.assert_array_equal(groom.points[tsv], plain.points)  # the TSV hair is untouched
    assert np.all(groom.shadow[groom.free] == 1.0) and groom.shadow[tsv].min() < 0.5
    assert np.all(groom.combed[groom.free] == 0) and np.all(groom.stu[groom.free][..., 2] == 1.0)
    for p in range(patches):  # each patch's free hairs after its own strands
        rows = np.flatnonzero(groom.patch == p)
        assert groom.free[rows].tolist() == [False] * style.patches[p].hairs + [True] * 12
    assert not inside(default_head(), groom.points).any()


@pytest.mark.slow
def test_free_hairs_swing_further_than_the_tsv_hair_and_stay_out_of_the_head(tmp_path, free_swing):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation
    from tsvpov.model.build import build_from_particles

    anim = load_animation(free_swing())
    interpolator = Interpolator(anim, checkpoints=tmp_path / "out")
    head = default_head()
    free_move, tsv_move = [], []
    for number in range(1, 25):
        frame = interpolator.frame(number)
        rest = interpolator._free_rest(number)
        simulated, (*_, driven) = interpolator.simulated(number), interpolator._driven(number)
        free_move.append(max(np.abs(f - r).max() for f, r in zip(frame.free, rest)))
        tsv_move.append(max(np.abs(s["u2"] - d["u2"]).max() for s, d in zip(simulated, driven)))
        for f, r in zip(frame.free, rest):  # the roots stay on the posed scalp
            np.testing.assert_allclose(f[:, 0], r[:, 0], atol=1e-12)
        if number in (10, 17):
            posed = head.posed(frame.pose)
            groom = build_from_particles(frame.style, list(frame.particles), head=posed, free=frame.free)
            assert not inside(posed, groom.points).any(), number
    assert max(free_move[:5]) < 1e-9 and max(free_move) > 1.5 * max(tsv_move)  # still until the turn
    # the free hairs are in the checkpoints: a run resumed at frame 24 gives the same hairs
    again = Interpolator(anim, checkpoints=tmp_path / "out").frame(24)
    for a, b in zip(again.free, frame.free):
        np.testing.assert_array_equal(a, b)


def test_the_dynamics_budget_counts_the_free_hairs(scenes, free_swing):
    from tsvpov.anim.keys import load_animation
    from tsvpov.util.budget import BudgetError, Limits, check_animation

    plain, free = load_animation(scenes / "swing.toml"), load_animation(free_swing(50))
    d = plain.dynamics
    points = 72 * d.substeps * (d.iterations + 1) * 255 * 1.5  # the curves' work, and some
    check_animation(plain, Limits(dynamics=points))
    try:  # 500 free hairs of 20 points: three passes each a substep
        check_animation(free, Limits(dynamics=points))
    except BudgetError as e:
        assert e.key == "dynamics.substeps" and "--limit dynamics=" in str(e), str(e)
    else:
        raise AssertionError("the free hairs' work was not counted")


@pytest.mark.slow
def test_free_hairs_settle_after_the_head_stops(free_swing):
    from tsvpov.anim.interpolate import Interpolator
    from tsvpov.anim.keys import load_animation

    anim = load_animation(free_swing(12))
    interpolator = Interpolator(anim)
    energy = []  # per frame and free hair: its kinetic energy
    for number in range(anim.first, anim.last + 1):
        interpolator.simulated(number)
        energy.append(0.5 * np.sum(interpolator._sim[0].hairs.v ** 2, axis=(0, 1)))
    energy = np.array(energy)
    total = energy.sum(axis=1)
    # the swing's energy, half a second at a time from frame 25, falls about as the damping
    # predicts (the hairs' own springs and the head make it a factor 3 either way)
    peaks = total[24:72].reshape(4, 12).max(axis=1)
    falls = peaks[1:] / peaks[:-1] / np.exp(-anim.dynamics.damping * 0.5)
    assert np.all((1 / 3 < falls) & (falls < 3)), falls
    # and every hair comes to rest: none keeps swinging on its own
    assert np.all(energy[-1] < 1e-3 * energy.max(axis=0)), (energy[-1] / energy.max(axis=0)).max()
