"""The calibration report, and the comparison of a calibrated rig with a known truth."""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from lsvls_core.camera import PinholeCamera
from lsvls_core.rig import Site


def rotation_angle_deg(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Angle of the rotation taking ``r_b`` to ``r_a``, deg."""
    c = 0.5 * (np.trace(r_a.T @ r_b) - 1.0)
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


def axis_angle_deg(a: PinholeCamera, b: PinholeCamera) -> float:
    """Angle between the optical axes (z columns) of two cameras, deg."""
    c = float(a.rotation[:, 2] @ b.rotation[:, 2])
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


@dataclass
class CameraReport:
    """One camera's calibration.

    samples : wand marker observations used; frames : wand frames it saw with others
    rejected : its observations dropped as ghosts or outliers
    reprojection_rms_px : RMS over u and v of its final residuals, px
    position_change_m, rotation_change_deg, focal_change_percent (fx),
    principal_point_change_px : calibrated minus rig file
    distortion : calibrated (k1, k2, p1, p2, k3)
    position_sigma_m, axis_sigma_deg, focal_sigma_percent : 1-sigma from the adjustment
        (zero for the reference camera's pose, which fixes the gauge)
    image_coverage : fraction of a 8 x 6 grid of image cells holding observations
    out_of_plane_m : standard deviation of its wand points about their best plane, m
    calibrated : False when the camera was left at its site values
    problems : why the camera is poorly constrained or was not calibrated
    """

    camera_id: int
    samples: int = 0
    frames: int = 0
    rejected: int = 0
    reprojection_rms_px: float = math.nan
    position_change_m: float = math.nan
    rotation_change_deg: float = math.nan
    focal_change_percent: float = math.nan
    principal_point_change_px: float = math.nan
    distortion: tuple[float, ...] = ()
    position_sigma_m: float = math.nan
    axis_sigma_deg: float = math.nan
    focal_sigma_percent: float = math.nan
    image_coverage: float = 0.0
    out_of_plane_m: float = 0.0
    calibrated: bool = True
    problems: list[str] = field(default_factory=list)


@dataclass
class CalibrationReport:
    """The whole calibration: per camera, overall, and the world-frame step.

    reprojection_rms_px : RMS over u and v of all final residuals, px
    wand_frames : frames seen by >= 2 cameras; observations / rejected : counts
    world_frame : a summary line of the ground-plane step ('' when not done)
    cpu_time_s : process CPU time of the calibration, s
    """

    cameras: list[CameraReport]
    reference_camera: int
    reprojection_rms_px: float
    wand_frames: int
    observations: int
    rejected: int
    world_frame: str
    cpu_time_s: float

    @property
    def poorly_constrained(self) -> list[CameraReport]:
        """Cameras with problems (left uncalibrated or weakly determined)."""
        return [c for c in self.cameras if c.problems]

    def format(self) -> str:
        """A plain-text table and the list of problems."""
        lines = [f'wand frames {self.wand_frames}, observations {self.observations}, '
                 f'rejected {self.rejected}, reprojection RMS {self.reprojection_rms_px:.3f} px'
                 f' (u and v), CPU {self.cpu_time_s:.1f} s, reference camera '
                 f'{self.reference_camera}',
                 f'world frame: {self.world_frame or "not set (site pose of the reference)"}',
                 'cam samples rms_px  dpos_mm drot_deg dfocal_% dpp_px   k1       '
                 'sd_pos_mm sd_axis_deg sd_f_% cover',
                 ]
        for c in self.cameras:
            k1 = c.distortion[0] if c.distortion else math.nan
            lines.append(
                f'{c.camera_id:3d} {c.samples:7d} {c.reprojection_rms_px:6.3f} '
                f'{1e3 * c.position_change_m:8.1f} {c.rotation_change_deg:8.3f} '
                f'{c.focal_change_percent:8.2f} {c.principal_point_change_px:6.1f} '
                f'{k1:8.4f} {1e3 * c.position_sigma_m:9.3f} {c.axis_sigma_deg:11.4f} '
                f'{c.focal_sigma_percent:6.3f} {c.image_coverage:5.2f}')
        for c in self.poorly_constrained:
            state = 'not calibrated' if not c.calibrated else 'poorly constrained'
            lines.append(f'camera {c.camera_id} {state}: ' + '; '.join(c.problems))
        return '\n'.join(lines)


@dataclass(frozen=True)
class RigErrors:
    """A calibrated rig against the truth, over the cameras of both.

    position_m, axis_deg, focal_percent : per camera (by id); *_rms the RMS over them
    """

    position_m: dict[int, float]
    axis_deg: dict[int, float]
    focal_percent: dict[int, float]

    @staticmethod
    def _rms(values: dict[int, float]) -> float:
        return float(np.sqrt(np.mean(np.square(list(values.values())))))

    @property
    def position_rms_m(self) -> float:
        """RMS camera position error, m."""
        return self._rms(self.position_m)

    @property
    def axis_rms_deg(self) -> float:
        """RMS optical-axis direction error, deg."""
        return self._rms(self.axis_deg)

    @property
    def focal_rms_percent(self) -> float:
        """RMS relative error of fx and fy, percent."""
        return self._rms(self.focal_percent)

    def format(self) -> str:
        """One line: the three RMS errors and the worst camera of each."""
        worst = {k: max(v, key=lambda c: abs(v[c])) for k, v in
                 (('pos', self.position_m), ('axis', self.axis_deg),
                  ('focal', self.focal_percent))}
        return (f'against the truth: position RMS {1e3 * self.position_rms_m:.2f} mm '
                f'(worst camera {worst["pos"]}: {1e3 * self.position_m[worst["pos"]]:.2f}), '
                f'optical axis RMS {self.axis_rms_deg:.4f} deg (worst {worst["axis"]}: '
                f'{self.axis_deg[worst["axis"]]:.4f}), focal RMS '
                f'{self.focal_rms_percent:.3f} % (worst {worst["focal"]}: '
                f'{self.focal_percent[worst["focal"]]:.3f})')


def compare_rigs(calibrated: Site, truth: Site, camera_ids: tuple[int, ...] | None = None
                 ) -> RigErrors:
    """Errors of ``calibrated`` against ``truth`` for ``camera_ids`` (default all of truth)."""
    ids = camera_ids if camera_ids is not None else truth.camera_ids
    pos, axis, focal = {}, {}, {}
    for cid in ids:
        a, b = calibrated.camera(cid), truth.camera(cid)
        pos[cid] = float(np.linalg.norm(a.position - b.position))
        axis[cid] = axis_angle_deg(a, b)
        focal[cid] = float(100.0 * np.sqrt(0.5 * ((a.fx / b.fx - 1.0) ** 2
                                                  + (a.fy / b.fy - 1.0) ** 2)))
    return RigErrors(pos, axis, focal)


def plane_error_mm(cameras, truth: Site, step_s: float = 0.1) -> float:
    """RMS over a lap and the cameras that see it of the markers' error on their plane when
    the true cameras' pixels are read through ``cameras`` (mm): what tracking inherits from
    a camera model. NaN when no true camera sees the markers.
    """
    route = truth.route
    errors = []
    for t in np.arange(0.0, route.lap_period, step_s):
        x, y, z, yaw = route.state_at(t)[:4]
        pts = truth.markers.world_points(x, y, z, yaw)
        for cam, true_cam in zip(cameras, truth.cameras):
            if true_cam.sees(pts, 0.0).all():
                seen = cam.pixel_to_plane(true_cam.project(pts), route.height)
                errors.append(np.hypot(*(seen - pts)[:, :2].T))
    if not errors:
        return math.nan
    return 1e3 * float(np.sqrt(np.mean(np.square(np.concatenate(errors)))))
