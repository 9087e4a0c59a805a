"""Robot model: a Pinocchio model with one collision ellipsoid per link.

The model is built once and never modified afterwards (Pinocchio's model/data split): every
consumer creates its own ``pin.Data`` with :meth:`RobotModel.create_data`. Each link ellipsoid
is registered as an operational frame of the model at construction, so that its centre ``C`` and
its axes ``E`` come straight out of ``data.oMf`` after a forward-kinematics pass.

Ellipsoid frame ``E``: origin at the centre, x axis along the link (semi-axis ``a``), y and z
across it (semi-axis ``b``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from .._compiled import call_kernel, lazy_kernels
from ..exceptions import ConfigError, ModelError
from .description import RobotDescription, paper_arm_urdf_path
from .ellipsoid import LinkEllipsoid
from .joint_space import configuration, positions
from .limits import JointLimits, continuous_joint_mask

__all__ = [
    'LinkEllipsoid',
    'EllipsoidKinematics',
    'RobotModel',
    'LimitOverride',
    'EllipsoidSource',
    'paper_arm_urdf_path',
    'fit_ellipsoid_between_joints',
    'fit_ellipsoids_from_collision',
]

kernels = lazy_kernels(__package__)


@dataclass(frozen=True)
class EllipsoidKinematics:
    """Poses and Jacobians of all link ellipsoids at one configuration.

    Attributes:
        p_WC: Centres in world [m], shape (L, 3).
        R_WE: Ellipsoid axes in world, shape (L, 3, 3); column 0 is the long axis.
        J_lin: Translational Jacobians of the centres, world axes [m/rad], shape (L, 3, n).
        J_ang: Angular Jacobians of the links, world axes [1], shape (L, 3, n).
        a: Semi-axes along [m], shape (L,).
        b: Semi-axes across [m], shape (L,).
    """

    p_WC: np.ndarray
    R_WE: np.ndarray
    J_lin: np.ndarray
    J_ang: np.ndarray
    a: np.ndarray
    b: np.ndarray


@dataclass(frozen=True)
class LimitOverride:
    """Parameter values that replace a URDF joint limit.

    Attributes:
        name: Full parameter name, for error messages.
        values: One value for every joint, or one per velocity DoF; None keeps the URDF's.
    """

    name: str
    values: tuple[float, ...] | None = None


EllipsoidSource = Callable[[pin.Model, pin.GeometryModel], tuple[LinkEllipsoid, ...]]
"""A fit of link ellipsoids to a (reduced) model and its collision geometry."""

_LIMIT_FIELDS = {
    'lower_rad': 'lower position',
    'upper_rad': 'upper position',
    'velocity_rad_s': 'velocity',
    'effort_nm': 'effort',
}


@dataclass(frozen=True)
class RobotModel:
    """A Pinocchio model, its end-effector frame, its link ellipsoids and its joint limits.

    Build it with :meth:`from_description` (or :meth:`from_urdf`). ``model`` is the reduced
    model: the joints of ``locked_joints`` are welded at their positions
    (``pin.buildReducedModel``) and every consumer (plant, controller, recorder) sees only the
    remaining joints. The Pinocchio model is owned by this object and is not modified after
    construction.

    Attributes:
        model: The (reduced) Pinocchio model, with one operational frame per ellipsoid.
        ee_frame: End-effector frame of the position task.
        ellipsoids: The link ellipsoids.
        limits: Joint limits per velocity DoF (URDF values with parameter overrides).
        description: The robot description it was built from (files, meshes), or None.
        locked_joints: Joint name -> locked position [rad or m] (mimic joints included).
    """

    model: pin.Model
    ee_frame: str
    ellipsoids: tuple[LinkEllipsoid, ...]
    limits: JointLimits | None = None
    description: RobotDescription | None = None
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    ee_frame_id: int = field(init=False)
    ellipsoid_frame_ids: tuple[int, ...] = field(init=False)
    a: np.ndarray = field(init=False, repr=False)
    b: np.ndarray = field(init=False, repr=False)
    _support: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [f.name for f in self.model.frames]
        if not self.model.existFrame(self.ee_frame):
            raise ModelError('unknown end-effector frame', name=self.ee_frame, valid=names)
        object.__setattr__(self, 'ee_frame_id', self.model.getFrameId(self.ee_frame))
        ids = []
        for ell in self.ellipsoids:
            frame_id = self.model.getFrameId(f'{ell.name}_ellipsoid')
            if frame_id >= len(self.model.frames):
                raise ModelError('ellipsoid frame missing: build with RobotModel.from_urdf')
            ids.append(frame_id)
        object.__setattr__(self, 'ellipsoid_frame_ids', tuple(ids))
        object.__setattr__(self, 'a', np.array([e.a for e in self.ellipsoids]))
        object.__setattr__(self, 'b', np.array([e.b for e in self.ellipsoids]))
        object.__setattr__(self, '_support', _velocity_support(self.model, ids))
        object.__setattr__(self, 'locked_joints', MappingProxyType(dict(self.locked_joints)))
        if self.limits is not None and self.limits.nv != self.model.nv:
            raise ModelError(f'joint limits for {self.limits.nv} DoF, model has {self.model.nv}')

    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | Path,
        ee_frame: str,
        ellipsoids: tuple[LinkEllipsoid, ...] | EllipsoidSource | None,
        gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81),
        locked_joints: Mapping[str, float] | None = None,
    ) -> RobotModel:
        """Load a URDF (meshes resolved by :mod:`.description`); see :meth:`from_description`."""
        return cls.from_description(
            RobotDescription.load(urdf_path), ee_frame, ellipsoids, gravity_m_s2, locked_joints
        )

    @classmethod
    def from_description(
        cls,
        description: RobotDescription,
        ee_frame: str,
        ellipsoids: tuple[LinkEllipsoid, ...] | EllipsoidSource | None,
        gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81),
        locked_joints: Mapping[str, float] | None = None,
        limit_overrides: Mapping[str, LimitOverride] | None = None,
    ) -> RobotModel:
        """Build the reduced model, its limits and its ellipsoids from a description.

        Args:
            description: Robot description (URDF with resolved meshes).
            ee_frame: Frame whose origin is the end effector of the position task.
            ellipsoids: Link ellipsoids; a fit called with the reduced model and its collision
                geometry; or ``None`` to fit them between joint origins.
            gravity_m_s2: Gravity in W as this model assumes it [m/s^2].
            locked_joints: Joint name -> position [rad or m] to weld. A ``<mimic>`` joint
                whose leader is locked is locked with it; one whose leader moves is an error
                (Pinocchio's forward dynamics cannot slave it).
            limit_overrides: ``lower_rad``, ``upper_rad``, ``velocity_rad_s``, ``effort_nm``
                -> parameter values replacing the URDF's (one, or one per remaining DoF).

        Raises:
            ModelError: unknown locked joint, free mimic joint, unknown frame, bad URDF.
            ConfigError: a joint without a limit in the URDF and none in ``limit_overrides``
                (named by its parameter), or an override of the wrong length.
        """
        full = description.build_model()
        locked = _with_mimics(full, description, dict(locked_joints or {}))
        joint_ids = [full.getJointId(name) for name in locked]
        q_ref = _locked_reference(full, locked)
        model = pin.buildReducedModel(full, joint_ids, q_ref) if joint_ids else full
        model.gravity = pin.Motion(np.asarray(gravity_m_s2, dtype=float), np.zeros(3))
        limits = _limits(model, dict(limit_overrides or {}))
        if ellipsoids is None:
            ellipsoids = fit_ellipsoid_between_joints(model)
        elif callable(ellipsoids):
            geometry = _reduced_geometry(description, full, joint_ids, q_ref)
            ellipsoids = ellipsoids(model, geometry)
        frame_names = [f.name for f in model.frames]
        for ell in ellipsoids:
            if not model.existFrame(ell.frame):
                raise ModelError(
                    f'ellipsoid {ell.name!r} refers to an unknown frame',
                    name=ell.frame,
                    valid=frame_names,
                )
            parent = model.frames[model.getFrameId(ell.frame)]
            placement = parent.placement * ell.L_T_E
            model.addFrame(
                pin.Frame(
                    f'{ell.name}_ellipsoid',
                    parent.parentJoint,
                    model.getFrameId(ell.frame),
                    placement,
                    pin.FrameType.OP_FRAME,
                )
            )
        return cls(
            model=model,
            ee_frame=ee_frame,
            ellipsoids=tuple(ellipsoids),
            limits=limits,
            description=description,
            locked_joints=locked,
        )

    def collision_geometry(self) -> pin.GeometryModel:
        """The URDF's collision geometry attached to :attr:`model` (locked joints welded).

        Geometry objects refer to frames by index; the ellipsoid frames are appended after
        the URDF's, so every index is valid in :attr:`model`.
        """
        if self.description is None:
            raise ModelError('no robot description: build with RobotModel.from_description')
        full = self.description.build_model()
        joint_ids = [full.getJointId(name) for name in self.locked_joints]
        q_ref = _locked_reference(full, dict(self.locked_joints))
        return _reduced_geometry(self.description, full, joint_ids, q_ref)

    @property
    def srdf_path(self) -> Path | None:
        """The SRDF of the description (self-collision pairs), or None."""
        return None if self.description is None else self.description.srdf_path

    @property
    def nq(self) -> int:
        """Number of configuration variables."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of joint velocities (degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the moving joints, in Pinocchio's order (one per velocity DoF)."""
        return tuple(self.model.names[1:])

    def positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions per DoF [rad or m] of a configuration (angles for continuous joints)."""
        return positions(self.model, q)

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """The Pinocchio configuration of joint positions ``x``, shape (nv,)."""
        return configuration(self.model, x)

    def create_data(self) -> pin.Data:
        """A fresh ``pin.Data`` for this model: each user owns its own."""
        return self.model.createData()

    def ellipsoid_kinematics(
        self, data: pin.Data, q: np.ndarray, update: bool = True
    ) -> EllipsoidKinematics:
        """Poses and Jacobians of every link ellipsoid at ``q``.

        Runs ``computeJointJacobians`` (which includes forward kinematics) unless ``update`` is
        False because ``data`` already holds them for ``q`` (e.g. after ``computeAllTerms``),
        then ``updateFramePlacements``.
        """
        model = self.model
        if update:
            pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        # The placements from Pinocchio; the frame Jacobians from its joint Jacobians (data.J,
        # which the kinematics above computed) in one compiled call instead of one
        # getFrameJacobian call per ellipsoid.
        ids, nv = self.ellipsoid_frame_ids, model.nv
        H_WE = np.empty((len(ids), 4, 4))
        oMf = data.oMf
        for k, frame_id in enumerate(ids):
            H_WE[k] = oMf[frame_id].np
        p_WC, R_WE = np.empty((len(ids), 3)), np.empty((len(ids), 3, 3))
        J_lin, J_ang = np.empty((len(ids), 3, nv)), np.empty((len(ids), 3, nv))
        outputs = (p_WC, R_WE, J_lin, J_ang)
        call_kernel(kernels().frame_kinematics, (H_WE, data.J), self._support, *outputs)
        return EllipsoidKinematics(p_WC, R_WE, J_lin, J_ang, self.a, self.b)

    def neutral(self) -> np.ndarray:
        """The neutral configuration of the model."""
        return pin.neutral(self.model)


def _velocity_support(model: pin.Model, frame_ids) -> np.ndarray:
    """(L, nv) int8: 1 where velocity DoF k moves frame i (its parent joint's supports)."""
    support = np.zeros((len(frame_ids), model.nv), dtype=np.int8)
    for i, frame_id in enumerate(frame_ids):
        for joint_id in model.supports[model.frames[frame_id].parentJoint][1:]:  # not 'universe'
            joint = model.joints[joint_id]
            support[i, joint.idx_v : joint.idx_v + joint.nv] = 1
    return support


def fit_ellipsoid_between_joints(
    model: pin.Model, radius_m: float = 0.05, margin: float = 1.0
) -> tuple[LinkEllipsoid, ...]:
    """One ellipsoid per moving link, from its joint origin to its child joint (or frame) origin.

    The ellipsoid contains a cylinder of the given radius between the two origins: semi-axes
    ``a = sqrt(2) h`` and ``b = sqrt(2) r`` (h the half length) contain the cylinder's rims,
    scaled by ``margin`` >= 1.

    Args:
        model: Pinocchio model (not modified).
        radius_m: Radius of the link cylinder [m].
        margin: Scale factor applied to both semi-axes.
    """
    ellipsoids = []
    for joint_id in range(1, model.njoints):
        children = [j for j in range(1, model.njoints) if model.parents[j] == joint_id]
        if children:
            tip = model.jointPlacements[children[0]].translation
        else:
            # Last link: up to the farthest frame attached to it (e.g. the end effector).
            attached = [f.placement.translation for f in model.frames if f.parentJoint == joint_id]
            tip = max(attached, key=np.linalg.norm) if attached else np.zeros(3)
        half = 0.5 * float(np.linalg.norm(tip))
        if half < 1e-6:
            continue
        body = [
            f.name
            for f in model.frames
            if f.parentJoint == joint_id and f.type == pin.FrameType.BODY
        ]
        if not body:
            continue
        ellipsoids.append(
            LinkEllipsoid(
                name=body[0],
                frame=body[0],
                p_LC=0.5 * np.asarray(tip),
                axis_L=np.asarray(tip),
                a=margin * np.sqrt(2.0) * half,
                b=margin * np.sqrt(2.0) * radius_m,
            )
        )
    return tuple(ellipsoids)


def fit_ellipsoids_from_collision(
    urdf_path: str | Path,
    margin: float = 1.0,
    package_dirs: tuple[str, ...] | list[str] = (),
    group: str = 'link',
) -> tuple[LinkEllipsoid, ...]:
    """One tight prolate ellipsoid per link, enclosing the URDF's collision geometry.

    The minimum-volume prolate ellipsoid around the principal axes of the minimum-volume
    enclosing ellipsoid of each link's collision vertices (:mod:`.ellipsoid_fit`); geometry on
    the fixed base is left out. ``group`` is ``'link'``, ``'joint'`` or ``'object'``.
    """
    from .ellipsoid_fit import fit_link_ellipsoids

    model = pin.buildModelFromUrdf(str(urdf_path))
    try:
        geom = pin.buildGeomFromUrdf(
            model, str(urdf_path), pin.GeometryType.COLLISION, package_dirs=list(package_dirs)
        )
    except (RuntimeError, ValueError) as err:
        raise ModelError(f'cannot load the collision geometry of {urdf_path}: {err}') from err
    ellipsoids, _ = fit_link_ellipsoids(model, geom, margin=margin, group=group)
    return ellipsoids


def _with_mimics(
    full: pin.Model, description: RobotDescription, locked: dict[str, float]
) -> dict[str, float]:
    """``locked`` checked against the model, plus the mimic joints that follow a locked joint."""
    names = list(full.names[1:])
    unknown = [n for n in locked if n not in names]
    if unknown:
        raise ModelError(f'unknown locked joints {unknown}', name=unknown[0], valid=names)
    for joint, mimic in description.mimics.items():
        if joint in locked or joint not in names:
            continue
        if mimic.leader not in locked:
            raise ModelError(
                f'mimic joint {joint!r} follows {mimic.leader!r}, which is not locked: lock '
                f'both (the forward dynamics cannot slave a mimic joint)',
                name=joint,
                valid=names,
            )
        locked[joint] = mimic.multiplier * locked[mimic.leader] + mimic.offset
    continuous = continuous_joint_mask(full)
    for name, value in locked.items():
        joint = full.joints[full.getJointId(name)]
        if continuous[joint.idx_v]:
            continue
        lo, hi = full.lowerPositionLimit[joint.idx_q], full.upperPositionLimit[joint.idx_q]
        if lo < hi and not lo - 1e-9 <= value <= hi + 1e-9:
            raise ModelError(
                f'locked joint {name!r} at {value}: outside its URDF limits [{lo}, {hi}]',
                name=name,
            )
    return locked


def _locked_reference(full: pin.Model, locked: Mapping[str, float]) -> np.ndarray:
    """The full configuration with the locked joints at their positions (others neutral)."""
    x = positions(full, pin.neutral(full))
    for name, value in locked.items():
        x[full.joints[full.getJointId(name)].idx_v] = value
    return configuration(full, x)


def _reduced_geometry(
    description: RobotDescription, full: pin.Model, joint_ids: list[int], q_ref: np.ndarray
) -> pin.GeometryModel:
    geometry = description.build_geometry(full)
    if not joint_ids:
        return geometry
    return pin.buildReducedModel(full, geometry, joint_ids, q_ref)[1]


def _limits(model: pin.Model, overrides: Mapping[str, LimitOverride]) -> JointLimits:
    """The URDF limits of ``model`` with parameter overrides; ConfigError for a missing one.

    Pinocchio stores a URDF without a velocity or effort limit as +inf (or 0 when written so),
    and a revolute or prismatic joint without position limits as ``lower = upper``: those
    joints need a parameter value.
    """
    names = list(model.names[1:])
    nv = model.nv
    urdf = _urdf_limits(model)
    bounded = ~continuous_joint_mask(model)
    missing = {
        'lower_rad': bounded & ~(urdf['lower_rad'] < urdf['upper_rad']),
        'velocity_rad_s': ~(np.isfinite(urdf['velocity_rad_s']) & (urdf['velocity_rad_s'] > 0)),
        'effort_nm': ~(np.isfinite(urdf['effort_nm']) & (urdf['effort_nm'] > 0)),
    }
    missing['upper_rad'] = missing['lower_rad']
    out = {}
    for key, what in _LIMIT_FIELDS.items():
        override = overrides.get(key)
        values = urdf[key].copy()
        if override is not None and override.values is not None:
            given = override.values
            if len(given) not in (1, nv):
                raise ConfigError(override.name, list(given), f'one value or {nv} (one per joint)')
            values = np.full(nv, float(given[0])) if len(given) == 1 else np.array(given, float)
            if key in ('lower_rad', 'upper_rad'):
                values = np.where(bounded, values, urdf[key])  # continuous joints stay free
        elif missing[key].any():
            bad = [names[i] for i in np.flatnonzero(missing[key])]
            name = override.name if override is not None else f'robot {what} limit'
            raise ConfigError(
                name,
                None,
                f'a value for joints {bad} (their URDF gives no {what} limit): '
                f'one value or {nv} (one per joint)',
            )
        out[key] = values
    try:
        return JointLimits(**out)
    except ConfigError as err:
        key = err.name.split('.')[-1]
        name = overrides[key].name if key in overrides else err.name
        raise ConfigError(name, err.value, err.allowed) from err


def _urdf_limits(model: pin.Model) -> dict[str, np.ndarray]:
    """The raw URDF limits per velocity DoF (no validation), continuous joints (-inf, +inf)."""
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    continuous = continuous_joint_mask(model)
    for joint in model.joints[1:]:
        if not continuous[joint.idx_v]:
            lower[joint.idx_v] = model.lowerPositionLimit[joint.idx_q]
            upper[joint.idx_v] = model.upperPositionLimit[joint.idx_q]
    return {
        'lower_rad': lower,
        'upper_rad': upper,
        'velocity_rad_s': np.array(model.velocityLimit, dtype=float),
        'effort_nm': np.array(model.effortLimit, dtype=float),
    }
