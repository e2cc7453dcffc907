"""§5 and Plate 3: the frames of an animation, interpolated between its keys.

"A global animation for each thin shell volume can be generated with simply deforming the
reference surface"; "we prepared two sets of hairstyles and performed linear interpolation
(morphing) between them". An animation file names hairstyles at key frames and, optionally,
poses: rotations, translations and control-point offsets of the boundary curves keyframed
over time (a head turn, a sway). For every frame:

* the boundary curves' control points, thicknesses, look and render settings are
  interpolated between the two keys around the frame, then posed;
* the combed particles, matched by strand index, are interpolated in normalised
  ``(s, t, u)`` — so the hair stays inside the shell — and the strands are rebuilt through
  that frame's shell, with the shadow recomputed from the interpolated density.

These readings of §5 are docs/paper-notes.md, note 19. The shadow noise is drawn from the
animation's seed, the same for every frame, so that it does not flicker.
"""

import collections
import hashlib
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from tsvpov import __version__
from tsvpov.anim.dynamics import Simulation, STATE_ARRAYS
from tsvpov.anim.keys import CURVES, EASINGS, Animation
from tsvpov.geometry.coons import CoonsPatch, PatchError
from tsvpov.geometry.head import Mesh, head_mesh
from tsvpov.geometry.pose import Pose
from tsvpov.model.build import comb_patch, Combed, free_particles, rest_free_strands
from tsvpov.model.hug import patch_shell
from tsvpov.model.shell import Shell
from tsvpov.shade.lights import Light
from tsvpov.style.hairstyle import Camera, Hairstyle
from tsvpov.util.arrays import ArchiveError, stored_arrays, write_arrays
from tsvpov.util.constants import CHECKPOINT_MIN_LIMIT, CHECKPOINT_OVERHEAD, CHECKPOINT_SIZE_FACTOR
from tsvpov.util.errors import HairstyleError, shown, TsvpovError
from tsvpov.util.files import describe_os_error, OutputError, read_regular, UnreadableInput


@dataclass(frozen=True)
class Frame:
    """Everything one frame needs: picklable, so that it can travel to a render worker."""

    number: int
    style: Hairstyle
    particles: tuple[Combed, ...]  # per patch
    pose: Pose  # of the surfaces, and of the head with them
    free: tuple[np.ndarray | None, ...] | None = None  # per patch, its free hairs as [dynamics] moved them, (m, K, 3)


class Interpolator:
    """Frames of an animation; combs each key's hairstyle once.

    With ``[dynamics]``, the boundary curves of each frame are simulated from the first
    frame on (:mod:`.dynamics`), in order; ``checkpoints`` (a folder, or None) keeps the
    simulation's state after every frame, so that a later run starts from the last one
    before the frames it needs instead of from the first frame.
    """

    def __init__(self, animation: Animation, *, checkpoints: str | os.PathLike[str] | None = None) -> None:
        self.animation = animation
        self._combed: collections.OrderedDict[int, list[Combed]] = collections.OrderedDict()
        self.checkpoints = checkpoints
        self._sim: tuple[Simulation, int] | None = None  # (Simulation, the frame it is at)
        self._simulated: collections.OrderedDict[int, list[dict[str, np.ndarray]]] = collections.OrderedDict()
        self._simulated_chains: dict[int, list[np.ndarray | None]] = {}
        # per key: its free hairs at rest, and their chains
        self._rest: collections.OrderedDict[int, list[np.ndarray | None]] = collections.OrderedDict()
        self._rest_chains: collections.OrderedDict[int, list[np.ndarray | None]] = collections.OrderedDict()
        self._head: tuple[Mesh | None] | None = None

    #: Combed keys kept: frames go in order, so a span's two keys and the next one suffice;
    #: an animation of thousands of keys does not keep them all.
    CACHED_KEYS = 3

    def combed(self, i: int) -> list[Combed]:
        """Key ``i``'s combed particles per patch (combed once while it stays cached)."""
        def make():
            style = self.animation.keys[i].hairstyle
            return [comb_patch(p, j, style) for j, p in enumerate(style.patches)]

        return self._cached(self._combed, i, make)

    def _cached(self, cache, i, make):
        """``cache[i]``, made by ``make()`` when missing; of ``CACHED_KEYS`` keys at most."""
        if i in cache:
            cache.move_to_end(i)
        else:
            cache[i] = make()
            while len(cache) > self.CACHED_KEYS:
                cache.popitem(last=False)
        return cache[i]

    def frame(self, number: int) -> Frame:
        """Everything frame ``number`` needs : Frame (combs the keys around it, once)."""
        i, w, style, pose = self.style(number)
        j = min(i + 1, len(self.animation.keys) - 1)
        ca, cb = self.combed(i), self.combed(j)
        particles = tuple(Combed(_mixv(x.initial, y.initial, w), _mixv(x.stu, y.stu, w),
                                 np.maximum(x.combed, y.combed)) for x, y in zip(ca, cb))
        free = self.free_strands(number) if self.animation.dynamics is not None and self._has_free else None
        return Frame(number, style, particles, pose, free)

    def _free_rest(self, number, *, chains=False):
        """Per patch, its free hairs as keyed and posed at frame ``number``, (m, K, 3), or
        None: each key's free hairs at rest, mixed between the two keys and posed, as the
        boundary curves are. ``chains``: their chains' points only, (m, P, 3)."""
        keys = self.animation.keys
        i, w = _span([k.frame for k in keys], [k.easing for k in keys], number)
        j = min(i + 1, len(keys) - 1)
        of_key = self._free_key_chains if chains else self._free_key_rest
        pose = self.pose(number)[0]
        return [None if x is None else pose.points(_mixv(x, y, w)) for x, y in zip(of_key(i), of_key(j))]

    def _free_key_chains(self, i):
        """Per patch, the chains of key ``i``'s free hairs at rest, unposed (kept)."""
        return self._cached(self._rest_chains, i, lambda: [self._chains(f) for f in self._free_key_rest(i)])

    def _free_key_rest(self, i):
        """Per patch, the free hairs of key ``i``'s hairstyle at rest, unposed (kept)."""

        def make():
            style, head = self.animation.keys[i].hairstyle, self._mesh()
            knots = self.combed(i)[0].stu[0, :, 1]  # every patch shares the particles' t
            return [None if not p.free_hairs else rest_free_strands(
                p, patch_shell(p, head), free_particles(p, k, style, knots), head, style.look.samples_per_segment)
                for k, p in enumerate(style.patches)]

        return self._cached(self._rest, i, make)

    def _chain_at(self, samples):
        """Which of a free hair's ``samples`` samples are its chain's points : (P,) int."""
        return np.rint(np.linspace(0, samples - 1, min(self.animation.dynamics.free_points, samples))).astype(np.intp)

    def _chains(self, strands):
        """Free hairs' samples (m, K, 3) to the points of their chains (m, P, 3)."""
        return None if strands is None else strands[:, self._chain_at(strands.shape[1])]

    def free_strands(self, number: int) -> tuple[np.ndarray | None, ...]:
        """Per patch, its free hairs at frame ``number`` as the dynamics moved them,
        (m, K, 3), or None: the rest shape plus the chain's displacement, interpolated
        between its points along the strand."""
        number = max(number, self.animation.first)
        self.simulated(number)
        rest, moved = self._free_rest(number), self._simulated_chains[number]
        out: list[np.ndarray | None] = []
        for strands, chain in zip(rest, moved):
            if strands is None:
                out.append(None)
                continue
            assert chain is not None  # a patch with free hairs has their chains
            K, P = strands.shape[1], chain.shape[1]
            at = self._chain_at(K)
            weight = np.stack([np.interp(np.arange(K), at, np.eye(P)[p]) for p in range(P)], axis=1)  # (K, P)
            out.append(strands + np.einsum("kp,mpd->mkd", weight, chain - self._chains(strands)))
        return tuple(out)

    def check(self, frames: Iterable[int]) -> None:
        """Build every frame's posed surfaces, combing nothing, so that a pose that is only
        invalid at some frame is found before any frame renders. (Under ``[dynamics]`` the
        surfaces as keyed and posed: the simulated ones are checked as each frame is made.)
        A checkpoints' folder that is not one of ours is refused here too."""
        if self.checkpoints is not None:
            self._checkpoint_folder()
        for number in frames:
            self.style(number, simulate=False)

    def style(self, number: int, *, simulate: bool = True) -> tuple[int, float, Hairstyle, Pose]:
        """The key span, its weight, the interpolated and posed hairstyle and the pose of a
        frame. A pose that folds or collapses a patch there is bad input in the animation.
        ``simulate=False`` leaves ``[dynamics]`` out: the curves as keyed and posed."""
        anim = self.animation
        i, w, a, b, pose, curves = self._driven(number)
        if anim.dynamics is not None and simulate:
            curves = self.simulated(number)
        patches = []
        for p, q, c in zip(a.patches, b.patches, curves):
            try:
                patches.append(_patch(p, q, w, c))
            except PatchError as e:
                key, change = (("dynamics", "Raise dynamics.stiffness or lower the poses' speed")
                               if anim.dynamics is not None else
                               ("pose" if anim.poses else "key", "Change the poses (or keys) around that frame"))
                raise HairstyleError(anim.source, key,
                                     f"at frame {number}, patch {p.name!r} is not a valid surface: "
                                     f"{str(e).rstrip('.')}. {change}.") from None
        style = replace(
            a, source=f"{anim.source} frame {number}", seed=anim.seed, patches=tuple(patches),
            shadow_th=_mix(a.shadow_th, b.shadow_th, w), shadow_noise=_mix(a.shadow_noise, b.shadow_noise, w),
            look=replace(a.look, root_radius=_mix(a.look.root_radius, b.look.root_radius, w),
                         tip_radius=_mix(a.look.tip_radius, b.look.tip_radius, w),
                         color=tuple(_mixv(a.look.color, b.look.color, w)),
                         tip_start=_mix(a.look.tip_start, b.look.tip_start, w)),
            render=_render(a.render, b.render, w),
        )
        return i, w, style, pose

    def _driven(self, number):
        """The key span, its weight, its two hairstyles, the pose and, per patch, the
        boundary curves' control points as keyed and posed at frame ``number``."""
        keys = self.animation.keys
        i, w = _span([k.frame for k in keys], [k.easing for k in keys], number)
        a, b = keys[i].hairstyle, keys[min(i + 1, len(keys) - 1)].hairstyle
        pose, offsets = self.pose(number)
        curves = [_driven_curves(p, q, w, offsets.get(p.name, {}), pose) for p, q in zip(a.patches, b.patches)]
        return i, w, a, b, pose, curves

    #: Simulated frames kept: frames are asked for in order.
    CACHED_FRAMES = 4

    def simulated(self, number: int) -> list[dict[str, np.ndarray]]:
        """Per patch, the boundary curves of frame ``number`` under ``[dynamics]``."""
        if number in self._simulated:
            return self._simulated[number]
        number = max(number, self.animation.first)
        if self._sim is None or self._sim[1] > number:
            self._sim = self._resume(number)
        sim, at = self._sim
        while at < number:
            at += 1
            *_, pose, driven = self._driven(at)
            head = self._mesh()
            chains = self._free_rest(at, chains=True) if self._has_free else None
            sim.step(driven, head=head.posed(pose) if head is not None else None, rotation=pose.rotation,
                     chains=chains)
            self._save(sim, at)
        self._sim = (sim, at)
        self._simulated[number] = curves = sim.curves()
        self._simulated_chains[number] = sim.chains()
        while len(self._simulated) > self.CACHED_FRAMES:
            gone, _ = self._simulated.popitem(last=False)
            self._simulated_chains.pop(gone, None)
        return curves

    @property
    def _has_free(self):
        return any(p.free_hairs for p in self.animation.keys[0].hairstyle.patches)

    def _mesh(self):
        if self._head is None:

            base = self.animation.keys[0].hairstyle
            self._head = (head_mesh(base.render.head, source=base.source),)
        return self._head[0]

    def _new_simulation(self):
        anim = self.animation
        *_, driven = self._driven(anim.first)
        chains = self._free_rest(anim.first, chains=True) if self._has_free else None
        return Simulation(anim.dynamics, driven, fps=anim.fps, meters_per_unit=anim.keys[0].hairstyle.meters_per_unit,
                          chains=chains)

    def _checkpoint(self, number):
        return Path(self.checkpoints) / CHECKPOINT_NAME.format(number)

    def _checkpoint_folder(self):
        """``OUTPUT/dynamics``, or None while there is none. One that is a link, not a folder
        or another user's is refused (:class:`UntrustedCheckpoint`): checkpoints would be
        read from, and written to, wherever it leads."""
        folder = Path(self.checkpoints) / Path(CHECKPOINT_NAME).parent
        try:
            st = os.lstat(folder)
        except (FileNotFoundError, NotADirectoryError):
            return None
        where = shown(folder, 200)
        if stat.S_ISLNK(st.st_mode):
            raise UntrustedCheckpoint(f"{where}: the dynamics checkpoints' folder is a symbolic link; tsvpov reads "
                                      "and writes checkpoints only in a folder of its own. Remove the link and run "
                                      "again (the folder is made anew), or render into another folder.")
        if not stat.S_ISDIR(st.st_mode):
            raise UntrustedCheckpoint(f"{where}: is not a folder, and tsvpov keeps the dynamics checkpoints "
                                      "there. Remove it and run again, or render into another folder.")
        if st.st_uid != os.geteuid():
            raise UntrustedCheckpoint(f"{where}: the dynamics checkpoints' folder belongs to another user (uid "
                                      f"{st.st_uid}); tsvpov reads and writes checkpoints only in a folder of its "
                                      "own. Remove it and run again, or render into another folder.")
        return folder

    def _state_digest(self):
        return hashlib.sha256(f"{__version__} {self.animation.digest()}".encode()).hexdigest()

    def _resume(self, number):
        """A simulation at the latest checkpointed frame up to ``number`` that belongs to
        this animation, or at the first frame : (Simulation, frame)."""
        sim = self._new_simulation()
        if self.checkpoints is not None and self._checkpoint_folder() is not None:
            for frame in range(number, self.animation.first, -1):
                state = _read_checkpoint(self._checkpoint(frame), self._state_digest(), sim.state())
                if state is not None:
                    sim.restore(state)
                    return sim, frame
        return sim, self.animation.first

    def _save(self, sim, number):
        if self.checkpoints is None:
            return

        path = self._checkpoint(number)
        if self._checkpoint_folder() is None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise OutputError(describe_os_error(e, path.parent)) from None
            self._checkpoint_folder()  # what stands there now: a link made meanwhile is refused
        digest = np.frombuffer(self._state_digest().encode(), np.uint8)
        write_arrays(path, {**sim.state(), "digest": digest})

    def pose(self, number: int) -> tuple[Pose, dict[str, dict[str, np.ndarray]]]:
        """The rigid :class:`~tsvpov.geometry.pose.Pose` about the first hairstyle's ``center`` and
        the curve offsets at a frame (identity and none without poses)."""
        poses = self.animation.poses
        center = self.animation.keys[0].hairstyle.center
        if not poses:
            return Pose.identity(center), {}
        i, w = _span([p.frame for p in poses], [p.easing for p in poses], number)
        p, q = poses[i], poses[min(i + 1, len(poses) - 1)]
        angles = _mixv(p.rotate, q.rotate, w)
        translate = _mixv(p.translate, q.translate, w)
        offsets: dict[str, dict[str, np.ndarray]] = {}
        for name in set(p.offsets) | set(q.offsets):
            offsets[name] = {}
            for c in set(p.offsets.get(name, {})) | set(q.offsets.get(name, {})):
                zero = np.zeros_like(p.offsets.get(name, {}).get(c, q.offsets.get(name, {}).get(c)))
                offsets[name][c] = _mixv(p.offsets.get(name, {}).get(c, zero),
                                         q.offsets.get(name, {}).get(c, zero), w)
        return Pose.from_angles(angles, center=center, translate=translate), offsets


def _span(frames, easings, number):
    """The key span around ``number`` and the eased weight of its second key (held outside)."""
    if number <= frames[0] or len(frames) == 1:
        return 0, 0.0
    if number >= frames[-1]:
        return len(frames) - 2, 1.0
    i = int(np.searchsorted(frames, number, side="right")) - 1
    x = (number - frames[i]) / (frames[i + 1] - frames[i])
    return i, float(EASINGS[easings[i + 1]](x))


def _mix(a, b, w):
    """``a`` to ``b`` by ``w``; exactly ``a`` and ``b`` at the ends, so key frames are the keys."""
    if w == 0.0:
        return a
    if w == 1.0:
        return b
    return a + (b - a) * w


def _mixv(a, b, w):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if w == 0.0:
        return a.copy()
    if w == 1.0:
        return b.copy()
    return a + (b - a) * w


def _driven_curves(p, q, w, offsets, pose):
    """One patch's boundary control points between two keys, offset and posed : {curve: (m, 3)}."""
    curves = {}
    for c in CURVES:
        pts = _mixv(getattr(p.shell.surface, c).points, getattr(q.shell.surface, c).points, w)
        if c in offsets:
            pts = pts + offsets[c]
        curves[c] = pose.points(pts)
    return curves


#: A frame's simulation state in the output folder (``[dynamics]``), beside its image.
CHECKPOINT_NAME = "dynamics/state_{:04d}.npz"


class UntrustedCheckpoint(TsvpovError):
    """A dynamics checkpoint, or its folder, that tsvpov did not write (a link, a FIFO, a
    pickle, a compressed or damaged archive, arrays of other shapes): bad input, exit 2."""

    exit_code = 2


def _read_checkpoint(path, digest, like):
    """The arrays of a checkpoint of this animation (``digest``) by name, the names and
    shapes of ``like`` (:meth:`tsvpov.anim.dynamics.Simulation.state`), or None for a missing one, one tsvpov
    wrote for another animation or version, or one whose simulation had blown up (not
    finite). Anything else is refused (:class:`UntrustedCheckpoint`): the file is read as
    a plain file of bounded size, and parsed without inflating or unpickling anything."""

    where = shown(path, 200)
    advice = (f" Checkpoints only save time: remove the folder {shown(Path(path).parent, 200)} and run again (the "
              "simulation starts from the first frame), or render into another folder.")
    if not os.path.lexists(path):
        return None
    size = sum(np.asarray(a).nbytes for a in like.values()) + 64 + CHECKPOINT_OVERHEAD * (len(like) + 2)
    try:
        data = read_regular(path, limit=max(CHECKPOINT_SIZE_FACTOR * size, CHECKPOINT_MIN_LIMIT),
                            what="dynamics checkpoint")
    except UnreadableInput as e:
        raise UntrustedCheckpoint(str(e).replace(" Copy the file itself into place.", "") + advice) from None
    try:
        mark = stored_arrays(data, {"digest": (np.uint8, (64,))}, allowed=STATE_ARRAYS + ("digest",))["digest"]
        if mark.tobytes() != digest.encode():
            return None  # another animation's, or another version's
        state = stored_arrays(data, {k: (np.float64, np.shape(a)) for k, a in like.items()},
                              allowed=tuple(like) + ("digest",))
    except ArchiveError as e:
        raise UntrustedCheckpoint(f"{where}: the dynamics checkpoint is not one tsvpov wrote for this animation "
                                  f"({e}); tsvpov does not read it.{advice}") from None
    return state if all(np.all(np.isfinite(a)) for a in state.values()) else None


def _patch(p, q, w, curves):
    surface = CoonsPatch.from_points(**curves)  # PatchError: the caller knows the frame
    shell = Shell(surface, _mix(p.shell.thickness, q.shell.thickness, w), p.shell.flip)
    color = tuple(_mixv(p.color, q.color, w))
    tips = tuple(_mixv(p.tips, q.tips, w))
    return replace(p, shell=shell, color=color, tip_color=None if tips == color else tips, hug=_mix(p.hug, q.hug, w))


def _render(a, b, w):
    cam = Camera(tuple(_mixv(a.camera.location, b.camera.location, w)),
                 tuple(_mixv(a.camera.look_at, b.camera.look_at, w)), _mix(a.camera.angle, b.camera.angle, w))
    lights = tuple(Light(tuple(_mixv(x.position, y.position, w)), tuple(_mixv(x.color, y.color, w)))
                   for x, y in zip(a.lights, b.lights))
    shading = _mix_fields(a.shading, b.shading, w)
    return replace(a, camera=cam, lights=lights, shading=shading, background=tuple(_mixv(a.background, b.background, w)),
                   head_color=tuple(_mixv(a.head_color, b.head_color, w)),
                   hair_opacity=_mix(a.hair_opacity, b.hair_opacity, w), fibre=_mix_fields(a.fibre, b.fibre, w))


def _mix_fields(a, b, w):
    """Two dataclasses of numbers (shading constants) mixed field by field."""
    return type(a)(**{f.name: _mix(getattr(a, f.name), getattr(b, f.name), w) for f in fields(a)})
