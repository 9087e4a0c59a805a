"""Robot model: a Pinocchio model with one collision ellipsoid per link.

The model is built once and never modified afterwards (Pinocchio's model/data split): every
consumer creates its own ``pin.Data`` with :meth:`RobotModel.create_data`. Each link ellipsoid
is registered as an operational frame of the model at construction, so that its centre ``C`` and
its axes ``E`` come straight out of ``data.oMf`` after a forward-kinematics pass.

Ellipsoid frame ``E``: origin at the centre, x axis along the link (semi-axis ``a``), y and z
across it (semi-axis ``b``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import ModelError

__all__ = [
    'LinkEllipsoid',
    'EllipsoidKinematics',
    'RobotModel',
    'paper_arm_urdf_path',
    'fit_ellipsoid_between_joints',
    'fit_ellipsoids_from_collision',
]


def paper_arm_urdf_path() -> Path:
    """Path of the shipped URDF of the paper's four-link spatial arm."""
    return Path(str(resources.files('collidability_ros') / 'description' / 'paper_arm.urdf'))


def _rotation_from_x_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation whose first column is ``axis`` (unit); the other two complete a right frame."""
    x = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.column_stack((x, y, np.cross(x, y)))


@dataclass(frozen=True)
class LinkEllipsoid:
    """A prolate collision ellipsoid rigidly attached to a link.

    Attributes:
        name: Name of the ellipsoid (used in telemetry and markers), usually the link name.
        frame: Pinocchio frame (link/body) the ellipsoid moves with.
        p_LC: Centre C in the link frame L [m], shape (3,).
        axis_L: Direction of the long axis in the link frame (normalised on construction).
        a: Semi-axis along the long axis [m].
        b: Semi-axis across it [m].
    """

    name: str
    frame: str
    p_LC: np.ndarray
    axis_L: np.ndarray
    a: float
    b: float

    def __post_init__(self) -> None:
        p_LC = np.asarray(self.p_LC, dtype=float).reshape(3)
        axis = np.asarray(self.axis_L, dtype=float).reshape(3)
        norm = float(np.linalg.norm(axis))
        if not np.all(np.isfinite(p_LC)):
            raise ModelError(f'ellipsoid {self.name!r}: centre must be finite, got {p_LC}')
        if not np.isfinite(norm) or norm < 1e-9:
            raise ModelError(
                f'ellipsoid {self.name!r}: axis must be a non-zero vector, got {axis}'
            )
        if not (self.a > 0.0 and self.b > 0.0):
            raise ModelError(
                f'ellipsoid {self.name!r}: semi-axes must be > 0 [m], got a={self.a}, b={self.b}'
            )
        object.__setattr__(self, 'p_LC', p_LC)
        object.__setattr__(self, 'axis_L', axis / norm)
        object.__setattr__(self, 'a', float(self.a))
        object.__setattr__(self, 'b', float(self.b))

    @property
    def L_T_E(self) -> pin.SE3:
        """Placement of the ellipsoid frame E in the link frame L."""
        return pin.SE3(_rotation_from_x_axis(self.axis_L), self.p_LC)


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
class RobotModel:
    """A Pinocchio model, its end-effector frame and its link ellipsoids.

    Build it with :meth:`from_urdf`. The Pinocchio model is owned by this object and is not
    modified after construction.
    """

    model: pin.Model
    ee_frame: str
    ellipsoids: tuple[LinkEllipsoid, ...]
    ee_frame_id: int = field(init=False)
    ellipsoid_frame_ids: tuple[int, ...] = field(init=False)
    a: np.ndarray = field(init=False, repr=False)
    b: np.ndarray = field(init=False, repr=False)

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

    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | Path,
        ee_frame: str,
        ellipsoids: tuple[LinkEllipsoid, ...] | None,
        gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81),
    ) -> RobotModel:
        """Load a URDF and attach the ellipsoids (fitted between joints when ``None``).

        Args:
            urdf_path: Robot description.
            ee_frame: Frame whose origin is the end effector of the position task.
            ellipsoids: Link ellipsoids, or ``None`` to fit them between joint origins.
            gravity_m_s2: Gravity in W as this model assumes it [m/s^2].
        """
        path = Path(urdf_path)
        if not path.is_file():
            raise ModelError(f'robot description not found: {path}')
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as err:
            raise ModelError(f'cannot parse URDF {path}: {err}') from err
        model.gravity = pin.Motion(np.asarray(gravity_m_s2, dtype=float), np.zeros(3))
        if ellipsoids is None:
            ellipsoids = fit_ellipsoid_between_joints(model)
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
        return cls(model=model, ee_frame=ee_frame, ellipsoids=tuple(ellipsoids))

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
        """Names of the moving joints, in Pinocchio's (configuration) order."""
        return tuple(self.model.names[1:])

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
        # One 4x4 pose and one 6 x n Jacobian per ellipsoid, split once for all (fewer copies).
        ids = self.ellipsoid_frame_ids
        H_WE = np.empty((len(ids), 4, 4))
        J = np.empty((len(ids), 6, model.nv))
        oMf, frame_jacobian = data.oMf, pin.getFrameJacobian
        for k, frame_id in enumerate(ids):
            H_WE[k] = oMf[frame_id].np
            J[k] = frame_jacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
        p_WC, R_WE = H_WE[:, :3, 3].copy(), H_WE[:, :3, :3].copy()
        J_lin, J_ang = J[:, :3].copy(), J[:, 3:].copy()
        return EllipsoidKinematics(p_WC, R_WE, J_lin, J_ang, self.a, self.b)

    def neutral(self) -> np.ndarray:
        """The neutral configuration of the model."""
        return pin.neutral(self.model)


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
