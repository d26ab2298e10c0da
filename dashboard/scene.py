"""The 3D rig in the viser scene: meshes revolved from the real profiles, moving with the run.

Geometry (scaled rig, metres, the frames of :mod:`rollerrig.rig_model.exudyn_rig.model`: x forward, y left, z
up, roller tops at z = 0): each wheelset is the revolution of its two wheel profiles ``w(y)`` (paper eq. (1),
:mod:`rollerrig.rig_model.profiles`) about the axle plus the axle; each roller the revolution of its two
running-band profiles ``r(y)`` (eq. (3)) plus the shaft. The bogie frame (side beams and transom)
and the half carbody are boxes; primary and secondary suspensions are drawn as cylinders between their
two bodies; every contact point carries its normal force (red) and tangential force (green) arrow.

Displayed poses exaggerate the displacements from the static pose by a factor ``k``: position
``p0 + k (p - p0)`` and attitude ``exp(k log(R R0^T)) R0``; the spin of wheelsets and rollers is
shown as it is (a coloured marker on every wheel and roller band makes it visible), so only the
wheelset attitude (yaw, roll) is exaggerated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.base.rig import RigConfig
from rollerrig.rig_model.base.vehicle import VehicleConfig
from rollerrig.rig_model.profiles import Mirrored, Profile, build_profile

Pose = tuple[np.ndarray, np.ndarray]
"""(position [m] (3,), rotation matrix (3, 3)) of a body in the global frame."""

WHEELSETS = ("wheelset_front", "wheelset_rear")
ROLLERS = ("roller_front", "roller_rear")
FRAMED_BODIES = ("half_carbody", "bogie")

COLOR_WHEEL = (170, 170, 180)
COLOR_ROLLER = (120, 130, 150)
COLOR_MARKER = (240, 200, 40)
COLOR_BOGIE = (60, 110, 200)
COLOR_CARBODY = (200, 120, 60)
COLOR_PRIMARY = (40, 180, 80)
COLOR_SECONDARY = (160, 60, 200)
COLOR_NORMAL = (220, 40, 40)
COLOR_TANGENTIAL = (30, 170, 60)

ARROW_LENGTH = 0.15
"""Length [m] of the normal-force arrow of the reference (static) wheel load."""
TANGENTIAL_MAGNIFICATION = 5.0
"""Tangential-force arrows are drawn this many times longer than the normal-force scale."""

N_SEGMENTS = 64
"""Facets around the axis of every revolved mesh."""


@dataclass(frozen=True)
class RigGeometry:
    """Scaled rig dimensions [m] and profiles for drawing, from the vehicle (full scale) and rig.

    Heights are above the roller tops (static, before the contact approach). The same conversions
    as :mod:`rollerrig.rig_model.exudyn_rig.parameters` (lengths / phi_L); the wheel profile as read is the
    left wheel's, the right wheel uses its mirror image (:mod:`rollerrig.rig_model.profiles`).
    """

    wheel_left: Profile
    wheel_right: Profile
    roller: Profile
    wheel_radius: float
    roller_radius: float
    half_wheelbase: float
    wheel_half_spacing: float
    band_half_spacing: float
    primary_half_spacing: float
    secondary_half_spacing: float
    secondary_height: float
    bogie_cg_height: float
    carbody_cg_height: float

    @classmethod
    def from_configs(cls, vehicle: VehicleConfig, rig: RigConfig) -> RigGeometry:
        phi = rig.scaling.phi_L
        geo = vehicle.geometry
        wheel_radius = vehicle.wheelset.nominal_wheel_radius / phi
        wheel_left = build_profile(vehicle.wheel_profile, wheel_radius, phi, body="wheel")
        return cls(
            wheel_left=wheel_left,
            wheel_right=Mirrored(wheel_left),
            roller=build_profile(rig.roller.profile, rig.roller.radius, phi, body="roller"),
            wheel_radius=wheel_radius,
            roller_radius=rig.roller.radius,
            half_wheelbase=0.5 * geo.bogie_wheelbase / phi,
            wheel_half_spacing=geo.half_tape_circle_spacing / phi,
            band_half_spacing=rig.roller.band_half_spacing,
            primary_half_spacing=geo.primary_half_lateral_spacing / phi,
            secondary_half_spacing=geo.secondary_half_lateral_spacing / phi,
            secondary_height=geo.secondary_attachment_height / phi,
            bogie_cg_height=vehicle.bogie.cg_height / phi,
            carbody_cg_height=vehicle.carbody.cg_height / phi,
        )

    def nominal_poses(self) -> dict[str, Pose]:
        """Static poses without contact approach (for a simulation without 3D bodies)."""
        a, eye = self.half_wheelbase, np.eye(3)
        return {
            "wheelset_front": (np.array([a, 0.0, self.wheel_radius]), eye),
            "wheelset_rear": (np.array([-a, 0.0, self.wheel_radius]), eye),
            "roller_front": (np.array([a, 0.0, -self.roller_radius]), eye),
            "roller_rear": (np.array([-a, 0.0, -self.roller_radius]), eye),
            "bogie": (np.array([0.0, 0.0, self.bogie_cg_height]), eye),
            "half_carbody": (np.array([0.0, 0.0, self.carbody_cg_height]), eye),
        }


# ------------------------------------------------------------------------------------------
# meshes
# ------------------------------------------------------------------------------------------


def revolve(y: np.ndarray, radius: np.ndarray, n_segments: int = N_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Closed mesh of the surface of revolution of ``radius(y)`` about the local y axis.

    Vertex ``(r cos t, y, r sin t)`` for every profile point and angle, plus a centre vertex
    closing each end. Returns ``(vertices (V, 3) float32, faces (F, 3) uint32)``.
    """
    y = np.asarray(y, dtype=float)
    r = np.asarray(radius, dtype=float)
    if y.ndim != 1 or y.shape != r.shape or y.size < 2 or np.any(r <= 0.0):
        raise ValueError("revolve: need matching 1-D y and positive radius arrays with >= 2 points")
    t = np.linspace(0.0, 2.0 * math.pi, n_segments, endpoint=False)
    n = y.size
    ring = np.stack(
        [
            r[:, None] * np.cos(t)[None, :],
            np.broadcast_to(y[:, None], (n, n_segments)),
            r[:, None] * np.sin(t)[None, :],
        ],
        axis=-1,
    ).reshape(-1, 3)
    centres = np.array([[0.0, y[0], 0.0], [0.0, y[-1], 0.0]])
    vertices = np.concatenate([ring, centres])
    i = np.arange(n - 1)[:, None]
    j = np.arange(n_segments)[None, :]
    jn = (j + 1) % n_segments
    a, b = i * n_segments + j, i * n_segments + jn
    c, d = a + n_segments, b + n_segments
    side = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    first, last = n * n_segments, n * n_segments + 1
    j0 = np.arange(n_segments)
    cap0 = np.stack([np.full(n_segments, first), j0, (j0 + 1) % n_segments], -1)
    top = (n - 1) * n_segments
    cap1 = np.stack([np.full(n_segments, last), top + (j0 + 1) % n_segments, top + j0], -1)
    faces = np.concatenate([side, cap0, cap1])
    return vertices.astype(np.float32), faces.astype(np.uint32)


def profile_mesh(profile: Profile, offset_y: float, n_points: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """Revolved mesh of ``profile`` over its domain, shifted by ``offset_y`` along the axis."""
    y = np.linspace(profile.y_min, profile.y_max, n_points)
    vertices, faces = revolve(y, profile.w(y))
    vertices[:, 1] += offset_y
    return vertices, faces


def cylinder_mesh(radius: float, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder about the local y axis from ``y0`` to ``y1``."""
    return revolve(np.array([y0, y1]), np.array([radius, radius]))


def merge_meshes(*meshes: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh from several (vertices concatenated, face indices offset)."""
    vertices, faces, offset = [], [], 0
    for v, f in meshes:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces).astype(np.uint32)


# ------------------------------------------------------------------------------------------
# rotations, batched (the scene updates ~25 times a second: one numpy/scipy call per batch)
# ------------------------------------------------------------------------------------------


def minimal_rotations(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotations (N, 3, 3) taking the unit vector ``a`` (3,) to each unit row of ``b``
    (N, 3): Rodrigues with the unnormalised axis ``v = a x b``,
    ``R = I + [v]x + [v]x^2 / (1 + a.b)`` (defined unless ``b = -a``)."""
    a0, a1, a2 = (float(x) for x in a)
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    v = np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)  # a x b
    skew = np.zeros((len(b), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    skew -= np.transpose(skew, (0, 2, 1))
    return np.eye(3) + skew + (skew @ skew) / (1.0 + b @ a)[:, None, None]


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) (w, x, y, z: viser's convention) of rotation matrices (N, 3, 3)."""
    return Rotation.from_matrix(rotations).as_quat(scalar_first=True)


def exaggerate_rotations(rotations: np.ndarray, references: np.ndarray, factor: float) -> np.ndarray:
    """``exp(factor log(R R0^T)) R0`` for each pair (N, 3, 3): the rotation from the reference
    scaled by ``factor`` about the same axis."""
    rel = Rotation.from_matrix(rotations @ np.transpose(references, (0, 2, 1))).as_rotvec()
    return Rotation.from_rotvec(factor * rel).as_matrix() @ references


def split_spin(rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R = A @ S`` for each wheelset rotation (N, 3, 3): ``A`` the smallest rotation taking e_y
    to the axle ``R e_y`` (yaw and roll), ``S = A^T R`` a rotation about y (the spin)."""
    attitude = minimal_rotations(np.array([0.0, 1.0, 0.0]), rotations[:, :, 1])
    return attitude, np.transpose(attitude, (0, 2, 1)) @ rotations


# ------------------------------------------------------------------------------------------
# the scene
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactForce:
    """One wheel-roller contact for drawing: point [m], normal and tangential force on the wheel
    [N], global frame; ``wheelset`` 0 (front) or 1 (rear)."""

    wheelset: int
    point: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray


PAIR_SIDES = {"front_left": (0, 1), "front_right": (0, -1), "rear_left": (1, 1), "rear_right": (1, -1)}
"""Contact pair name -> (wheelset index, side +1 left / -1 right), as in
:mod:`rollerrig.rig_model.contact`."""


def roller_normal(profile: Profile, point_band: np.ndarray) -> np.ndarray:
    """Outward unit normal of the roller surface ``x^2 + z^2 = r(y)^2`` (eq. (3)) at a point given
    in the roller band frame: ``grad = (x, -r r'(y), z)``, normalised."""
    x, y, z = (float(v) for v in point_band)
    r, dr, _ = profile.eval_scalar(y)
    n = np.array([x, -r * dr, z])
    return n / np.linalg.norm(n)


def split_contact_forces(contacts: list[dict], geometry: RigGeometry) -> list[ContactForce]:
    """Contacts as given by ``HilSimulation.contacts()`` (``pair`` name, global ``point`` [m],
    total ``force`` on the wheel [N]) split into normal and tangential parts along the roller's
    surface normal at the point (:func:`roller_normal`)."""
    g = geometry
    out = []
    for c in contacts:
        ws, side = PAIR_SIDES[str(c["pair"])]
        point = np.asarray(c["point"], dtype=float)
        force = np.asarray(c["force"], dtype=float)
        axis_x = g.half_wheelbase if ws == 0 else -g.half_wheelbase
        band_origin = np.array([axis_x, side * g.band_half_spacing, -g.roller_radius])
        n = roller_normal(g.roller, point - band_origin)
        normal = float(force @ n) * n
        out.append(ContactForce(ws, point, normal, force - normal))
    return out


class ContactArrows:
    """The contact points and their normal (red) and tangential (green) force arrows under
    ``/rig/contacts``: a normal-force arrow is ``ARROW_LENGTH x arrow_factor`` per
    ``force_reference`` (the largest normal force of the first contacts drawn, about the static
    wheel load), the tangential ones ``TANGENTIAL_MAGNIFICATION`` times longer."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.force_reference = 0.0
        self._nodes: dict[str, viser.SceneNodeHandle] = {}

    def update(
        self,
        poses: dict[str, Pose],
        shown: dict[str, Pose],
        attitudes: dict[str, np.ndarray],
        true_attitudes: np.ndarray,
        contacts: list[ContactForce],
        arrow_factor: float,
    ) -> None:
        """Contact points moved with their wheelset's displayed attitude (``attitudes``; the true
        ones of :data:`WHEELSETS` in ``true_attitudes`` (2, 3, 3)), and the force arrows."""
        if not self.force_reference and contacts:
            self.force_reference = max(float(np.linalg.norm(c.normal_force)) for c in contacts)
        scale = ARROW_LENGTH * arrow_factor / self.force_reference if self.force_reference else 0.0
        points, normal, tangential = [], [], []
        for c in contacts:
            ws = WHEELSETS[c.wheelset]
            p = poses[ws][0]
            point = shown[ws][0] + attitudes[ws] @ true_attitudes[c.wheelset].T @ (np.asarray(c.point) - p)
            points.append(point)
            normal.append([point, point + scale * np.asarray(c.normal_force)])
            tangential.append(
                [point, point + TANGENTIAL_MAGNIFICATION * scale * np.asarray(c.tangential_force)]
            )
        self._set_node("points", np.array(points).reshape(-1, 3))
        self._set_node("normal", np.array(normal).reshape(-1, 2, 3))
        self._set_node("tangential", np.array(tangential).reshape(-1, 2, 3))

    def _set_node(self, kind: str, points: np.ndarray) -> None:
        node = self._nodes.get(kind)
        if len(points) == 0:
            if node is not None and node.visible:
                node.visible = False
            return
        n = len(points)
        if node is not None and len(node.points) == n:
            node.points = points.astype(np.float32)
            if not node.visible:
                node.visible = True
            return
        if node is not None:
            node.remove()
        scene = self.server.scene
        name = f"/rig/contacts/{kind}"
        if kind == "points":
            node = scene.add_point_cloud(
                name, points, colors=(20, 20, 20), point_size=0.008, point_shape="circle"
            )
        else:
            color = COLOR_NORMAL if kind == "normal" else COLOR_TANGENTIAL
            node = scene.add_arrows(
                name, points, color, shaft_radius=0.0025, head_radius=0.006, head_length=0.012
            )
        self._nodes[kind] = node


class RigScene:
    """Scene nodes of the rig under ``/rig`` and their per-frame update.

    ``RigScene(server, geometry, reference_poses)``; ``reference_poses`` are the static poses
    (the simulation's ``body_poses()`` at t = 0). ``update(poses, contacts)`` moves everything,
    using ``exaggeration`` (displacement factor) and ``arrow_factor`` (of the force arrows,
    :class:`ContactArrows`).
    """

    def __init__(
        self, server: viser.ViserServer, geometry: RigGeometry, reference_poses: dict[str, Pose]
    ) -> None:
        missing = set(WHEELSETS + ROLLERS + FRAMED_BODIES) - set(reference_poses)
        if missing:
            raise ValueError(f"RigScene: body_poses() lacks {sorted(missing)}")
        self.server = server
        self.geometry = geometry
        self.reference = {
            k: (np.asarray(p, float), np.asarray(r, float)) for k, (p, r) in reference_poses.items()
        }
        self.exaggeration = 1.0
        self.arrow_factor = 1.0
        self.nodes: dict[str, viser.SceneNodeHandle] = {}
        self._springs = self._spring_attachments()
        # reference attitudes of the framed bodies and of the wheelsets (without their spin)
        att0, _ = split_spin(np.array([self.reference[n][1] for n in WHEELSETS]))
        self._reference_rotations = np.concatenate(
            [np.array([self.reference[n][1] for n in FRAMED_BODIES]), att0]
        )
        self._build()

    # ---------------------------------------------------------------- build
    def _build(self) -> None:
        g = self.geometry
        scene = self.server.scene
        # no HDRI environment map: its prefiltering takes seconds per frame with software WebGL
        # (headless Chromium/SwiftShader, weak GPUs); the default lights plus an ambient light
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient("/rig_ambient", intensity=0.6)
        self._root = scene.add_frame("/rig", show_axes=False)
        scene.add_grid(
            "/rig/ground", width=2.0, height=1.0, cell_size=0.05, position=(0.0, 0.0, -2.2 * g.roller_radius)
        )
        axle = g.wheel_radius * 0.18
        wheelset_mesh = merge_meshes(
            profile_mesh(g.wheel_left, g.wheel_half_spacing),
            profile_mesh(g.wheel_right, -g.wheel_half_spacing),
            cylinder_mesh(axle, -g.primary_half_spacing, g.primary_half_spacing),
        )
        roller_mesh = merge_meshes(
            profile_mesh(g.roller, g.band_half_spacing),
            profile_mesh(g.roller, -g.band_half_spacing),
            cylinder_mesh(0.3 * g.roller_radius, -1.4 * g.band_half_spacing, 1.4 * g.band_half_spacing),
        )
        for name in WHEELSETS:
            self._rotor(name, wheelset_mesh, COLOR_WHEEL, g.wheel_radius, g.wheel_half_spacing)
        for name in ROLLERS:
            self._rotor(name, roller_mesh, COLOR_ROLLER, g.roller_radius, g.band_half_spacing)
        self._bogie_frame()
        self._carbody()
        # suspensions: one batched unit cylinder (axis y), one instance per spring, scaled to its
        # radius and length (viser's fat line segments render very slowly in software WebGL)
        kinds = [kind for kind, *_rest in self._springs]
        self._spring_radius = np.array([0.012 if k == "primary" else 0.02 for k in kinds])
        positions, wxyzs, scales = self._spring_instances(self.reference)
        self.springs = scene.add_batched_meshes_simple(
            "/rig/springs",
            *cylinder_mesh(1.0, -0.5, 0.5),
            batched_wxyzs=wxyzs,
            batched_positions=positions,
            batched_scales=scales,
            batched_colors=np.array([COLOR_PRIMARY if k == "primary" else COLOR_SECONDARY for k in kinds]),
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
        )
        self.contacts = ContactArrows(self.server)

    def _rotor(
        self, name: str, mesh: tuple[np.ndarray, np.ndarray], color, radius: float, half_spacing: float
    ) -> None:
        scene = self.server.scene
        p, r = self.reference[name]
        node = scene.add_mesh_simple(
            f"/rig/{name}", *mesh, color=color, side="double", position=p, wxyz=quaternions(r[None])[0]
        )
        self.nodes[name] = node
        size = 0.12 * radius
        for side in (1, -1):
            scene.add_box(
                f"/rig/{name}/marker_{'left' if side > 0 else 'right'}",
                dimensions=(size, 0.02, size),
                color=COLOR_MARKER,
                position=(radius * 0.97, side * (half_spacing + 0.012), 0.0),
            )

    def _bogie_frame(self) -> None:
        g = self.geometry
        p, r = self.reference["bogie"]
        node = self.server.scene.add_frame(
            "/rig/bogie", show_axes=False, position=p, wxyz=quaternions(r[None])[0]
        )
        self.nodes["bogie"] = node
        beam_z = self._beam_height() - p[2]
        length = 2.0 * g.half_wheelbase * 1.3
        for side in (1, -1):
            self.server.scene.add_box(
                f"/rig/bogie/side_{'left' if side > 0 else 'right'}",
                dimensions=(length, 0.04, 0.03),
                color=COLOR_BOGIE,
                position=(0.0, side * g.primary_half_spacing, beam_z),
            )
        self.server.scene.add_box(
            "/rig/bogie/transom",
            dimensions=(0.08, 2.0 * g.primary_half_spacing, 0.035),
            color=COLOR_BOGIE,
            position=(0.0, 0.0, beam_z),
        )

    def _beam_height(self) -> float:
        """Height of the bogie side beams: above the axle, below the secondary springs."""
        g = self.geometry
        return 0.5 * (g.wheel_radius + g.secondary_height) + 0.02

    def _carbody(self) -> None:
        g = self.geometry
        p, r = self.reference["half_carbody"]
        bottom = g.secondary_height + 0.04
        top = 2.0 * p[2] - bottom
        height = max(top - bottom, 0.05)
        node = self.server.scene.add_frame(
            "/rig/half_carbody", show_axes=False, position=p, wxyz=quaternions(r[None])[0]
        )
        self.nodes["half_carbody"] = node
        self.server.scene.add_box(
            "/rig/half_carbody/body",
            dimensions=(2.0 * g.half_wheelbase * 1.8, 2.0 * g.secondary_half_spacing * 1.5, height),
            color=COLOR_CARBODY,
            opacity=0.2,
            position=(0.0, 0.0, 0.5 * (bottom + top) - p[2]),
        )

    def _spring_attachments(self) -> list[tuple[str, str, np.ndarray, str, np.ndarray]]:
        """(kind, body0, local point on body0, body1, local point on body1) of every spring."""
        g = self.geometry
        ref = self.reference
        beam = self._beam_height()
        out = []

        def local(body: str, point: np.ndarray) -> np.ndarray:
            """``point`` in the body frame; for a wheelset in its non-spinning (attitude) frame."""
            p, r = ref[body]
            if body in WHEELSETS:
                r = split_spin(r[None])[0][0]
            return r.T @ (point - p)

        for ws, x in zip(WHEELSETS, (g.half_wheelbase, -g.half_wheelbase), strict=True):
            axle_z = ref[ws][0][2]
            for side in (1, -1):
                y = side * g.primary_half_spacing
                box = local(ws, np.array([x, y, axle_z]))
                seat = local("bogie", np.array([x, y, beam - 0.015]))
                out.append(("primary", ws, box, "bogie", seat))
        for side in (1, -1):
            y = side * g.secondary_half_spacing
            bottom = local("bogie", np.array([0.0, y, beam + 0.015]))
            top = local("half_carbody", np.array([0.0, y, g.secondary_height + 0.04]))
            out.append(("secondary", "bogie", bottom, "half_carbody", top))
        return out

    def spring_ends(self, shown: dict[str, Pose], attitudes: dict[str, np.ndarray]) -> np.ndarray:
        """Both attachment points (S, 2, 3) of every spring; a wheelset attachment is its
        axlebox: it moves with the wheelset's attitude ``attitudes[name]``, not with its spin."""
        ends = np.empty((len(self._springs), 2, 3))
        for i, (_kind, b0, l0, b1, l1) in enumerate(self._springs):
            for j, (body, loc) in enumerate(((b0, l0), (b1, l1))):
                p, r = shown[body]
                ends[i, j] = p + attitudes.get(body, r) @ loc
        return ends

    def _spring_instances(self, shown: dict[str, Pose], attitudes: dict[str, np.ndarray] | None = None):
        """(positions, wxyzs, scales) of the spring cylinders for the displayed poses."""
        if attitudes is None:
            att, _ = split_spin(np.array([shown[n][1] for n in WHEELSETS]))
            attitudes = dict(zip(WHEELSETS, att, strict=True))
        ends = self.spring_ends(shown, attitudes)
        axis = ends[:, 1] - ends[:, 0]
        length = np.linalg.norm(axis, axis=1)
        rotations = minimal_rotations(np.array([0.0, 1.0, 0.0]), axis / length[:, None])
        scales = np.stack([self._spring_radius, length, self._spring_radius], axis=1)
        return 0.5 * (ends[:, 0] + ends[:, 1]), quaternions(rotations), scales

    # ---------------------------------------------------------------- update
    def shown_poses(
        self, poses: dict[str, Pose]
    ) -> tuple[dict[str, Pose], dict[str, np.ndarray], np.ndarray]:
        """Displayed (exaggerated) pose of every body, the displayed wheelset attitudes and the
        true ones (2, 3, 3) (:func:`split_spin`)."""
        k = self.exaggeration
        ref = self.reference
        shown: dict[str, Pose] = {}
        for name in (*FRAMED_BODIES, *WHEELSETS):
            p, p0 = poses[name][0], ref[name][0]
            shown[name] = (p0 + k * (p - p0), np.eye(3))
        att, spin = split_spin(np.array([poses[n][1] for n in WHEELSETS]))
        rot = np.concatenate([np.array([poses[n][1] for n in FRAMED_BODIES]), att])
        rot_shown = exaggerate_rotations(rot, self._reference_rotations, k)
        for name, r in zip(FRAMED_BODIES, rot_shown[:2], strict=True):
            shown[name] = (shown[name][0], r)
        attitudes = {}
        for i, name in enumerate(WHEELSETS):
            attitudes[name] = rot_shown[2 + i]
            shown[name] = (shown[name][0], rot_shown[2 + i] @ spin[i])
        for name in ROLLERS:
            shown[name] = poses[name]
        return shown, attitudes, att

    def update(self, poses: dict[str, Pose], contacts: list[ContactForce]) -> None:
        """Move every node to ``poses`` (true poses, exaggerated here) and redraw the contacts."""
        shown, attitudes, true_attitudes = self.shown_poses(poses)
        names = list(shown)
        wxyzs = quaternions(np.array([shown[n][1] for n in names]))
        positions, spring_wxyzs, scales = self._spring_instances(shown, attitudes)
        with self.server.atomic():
            for name, q in zip(names, wxyzs, strict=True):
                node = self.nodes[name]
                if name not in ROLLERS:  # the roller axes do not move
                    node.position = shown[name][0]
                node.wxyz = q
            self.springs.batched_positions = positions
            self.springs.batched_wxyzs = spring_wxyzs
            self.springs.batched_scales = scales
            self.contacts.update(poses, shown, attitudes, true_attitudes, contacts, self.arrow_factor)
