"""The site: camera rig, winder marker layout and designated route, from ``params/rig.yaml``.

File format (all lengths metres, angles in degrees where the key says ``_deg``)::

    lsvls_rig:
      frame_id: map
      route: {radius: 2.0, lap_period: 17.94, centre: [0.0, 0.0], height: 0.3}
      markers: {rear_separation: 0.4, front_offset: 0.5}
      camera_defaults: {width: 1024, height: 768, hfov_deg: 45.0, vfov_deg: 30.0}
      cameras:
        - id: 1
          position: [x, y, z]            # or spherical: {r: .., phi_deg: .., theta_deg: ..}
          look_at: [x, y, z]             # or orientation_xyzw: [qx, qy, qz, qw]
          right_hint: [x, y, z]          # optional, with look_at: image +u direction
          fx: 1236.1                     # optional overrides of camera_defaults
          distortion: [k1, k2, p1, p2, k3]  # optional plumb_bob, default camera_defaults
                                         # 'distortion' or zero
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np

from lsvls_core.camera import (
    focal_lengths_from_fov,
    PinholeCamera,
    position_from_spherical,
    quaternion_to_matrix,
    rotation_look_at,
)
from lsvls_core.config import (
    as_float,
    as_int,
    as_vector,
    check_keys,
    ConfigError,
    load_yaml_mapping,
    where,
)
from lsvls_core.markers import MarkerLayout
from lsvls_core.route import CircularRoute

TOP_KEY = 'lsvls_rig'
_CAMERA_KEYS = {'id', 'position', 'spherical', 'look_at', 'orientation_xyzw', 'right_hint',
                'fx', 'fy', 'cx', 'cy', 'width', 'height', 'distortion'}
_DEFAULT_KEYS = {'width', 'height', 'hfov_deg', 'vfov_deg', 'distortion'}


@dataclass(frozen=True)
class Site:
    """Everything geometric about the installation, in the world frame ``frame_id``."""

    cameras: tuple[PinholeCamera, ...]
    markers: MarkerLayout
    route: CircularRoute
    frame_id: str = 'map'
    source: str = '<memory>'

    def camera(self, camera_id: int) -> PinholeCamera:
        """The camera with ``camera_id``; KeyError if the rig has none."""
        for cam in self.cameras:
            if cam.camera_id == camera_id:
                return cam
        raise KeyError(f'camera {camera_id} is not in the rig {self.source}')

    @property
    def camera_ids(self) -> tuple[int, ...]:
        """Ids in file order."""
        return tuple(c.camera_id for c in self.cameras)

    def pair_of(self, camera_id: int) -> tuple[int, int]:
        """The paper's pair (1&2, 3&4, ...) that ``camera_id`` belongs to."""
        first = camera_id - (camera_id - 1) % 2
        return first, first + 1


def _parse_camera(entry: Any, defaults: dict[str, Any], source: str, index: int
                  ) -> PinholeCamera:
    entity = f'camera #{index + 1}'
    if isinstance(entry, dict) and 'id' in entry:
        entity = f'camera {entry["id"]}'
    check_keys(entry, _CAMERA_KEYS, ['id'], source, entity)
    camera_id = as_int(entry['id'], source, entity, 'id', minimum=1, maximum=99)
    has_pos, has_sph = 'position' in entry, 'spherical' in entry
    if has_pos == has_sph:
        raise ConfigError(f'{where(source, entity, "position")}: give exactly one of '
                          f'position or spherical')
    if has_pos:
        position = np.array(as_vector(entry['position'], 3, source, entity, 'position'))
    else:
        sph = check_keys(entry['spherical'], {'r', 'phi_deg', 'theta_deg'},
                         {'r', 'phi_deg', 'theta_deg'}, source, f'{entity}: spherical')
        position = position_from_spherical(
            as_float(sph['r'], source, entity, 'spherical.r', positive=True),
            math.radians(as_float(sph['phi_deg'], source, entity, 'spherical.phi_deg')),
            math.radians(as_float(sph['theta_deg'], source, entity, 'spherical.theta_deg',
                                  minimum=0.0, maximum=180.0)))
    has_look, has_quat = 'look_at' in entry, 'orientation_xyzw' in entry
    if has_look == has_quat:
        raise ConfigError(f'{where(source, entity, "look_at")}: give exactly one of '
                          f'look_at or orientation_xyzw')
    if has_look:
        target = np.array(as_vector(entry['look_at'], 3, source, entity, 'look_at'))
        hint = None
        if 'right_hint' in entry:
            hint = np.array(as_vector(entry['right_hint'], 3, source, entity, 'right_hint'))
        try:
            rotation = rotation_look_at(position, target, hint)
        except ValueError as exc:
            raise ConfigError(f'{where(source, entity, "look_at")}: {exc}') from exc
    else:
        quat = np.array(as_vector(entry['orientation_xyzw'], 4, source, entity,
                                  'orientation_xyzw'))
        if not np.linalg.norm(quat) > 1e-6:
            raise ConfigError(f'{where(source, entity, "orientation_xyzw")}: zero quaternion')
        rotation = quaternion_to_matrix(quat)
    width = as_int(entry.get('width', defaults['width']), source, entity, 'width', minimum=1)
    height = as_int(entry.get('height', defaults['height']), source, entity, 'height',
                    minimum=1)
    fx0, fy0 = focal_lengths_from_fov(width, height, math.radians(defaults['hfov_deg']),
                                      math.radians(defaults['vfov_deg']))
    fx = as_float(entry.get('fx', fx0), source, entity, 'fx', positive=True)
    fy = as_float(entry.get('fy', fy0), source, entity, 'fy', positive=True)
    cx = as_float(entry.get('cx', width / 2.0), source, entity, 'cx')
    cy = as_float(entry.get('cy', height / 2.0), source, entity, 'cy')
    distortion = defaults['distortion']
    if 'distortion' in entry:
        distortion = tuple(as_vector(entry['distortion'], 5, source, entity, 'distortion'))
    return PinholeCamera(camera_id=camera_id, position=position, rotation=rotation, fx=fx,
                         fy=fy, cx=cx, cy=cy, width=width, height=height,
                         distortion=distortion)


def site_from_dict(data: dict[str, Any], source: str = '<memory>') -> Site:
    """Validate and build a Site from the parsed YAML mapping (see module doc)."""
    check_keys(data, {TOP_KEY}, {TOP_KEY}, source, None)
    body = check_keys(data[TOP_KEY], {'frame_id', 'route', 'markers', 'camera_defaults',
                                      'cameras'}, {'cameras'}, source, TOP_KEY)
    frame_id = body.get('frame_id', 'map')
    if not isinstance(frame_id, str) or not frame_id:
        raise ConfigError(f'{where(source, TOP_KEY, "frame_id")}: must be a non-empty string')
    route_d = check_keys(body.get('route', {}), {'radius', 'lap_period', 'centre', 'height',
                                                 'start_azimuth_deg'}, (), source, 'route')
    centre = as_vector(route_d.get('centre', [0.0, 0.0]), 2, source, 'route', 'centre')
    route = CircularRoute(
        radius=as_float(route_d.get('radius', 2.0), source, 'route', 'radius', positive=True),
        lap_period=as_float(route_d.get('lap_period', 17.94), source, 'route', 'lap_period',
                            positive=True),
        centre_x=centre[0], centre_y=centre[1],
        height=as_float(route_d.get('height', 0.3), source, 'route', 'height'),
        start_azimuth=math.radians(as_float(route_d.get('start_azimuth_deg', 0.0), source,
                                            'route', 'start_azimuth_deg')))
    markers_d = check_keys(body.get('markers', {}), {'rear_separation', 'front_offset'}, (),
                           source, 'markers')
    markers = MarkerLayout(
        rear_separation=as_float(markers_d.get('rear_separation', 0.4), source, 'markers',
                                 'rear_separation', positive=True),
        front_offset=as_float(markers_d.get('front_offset', 0.5), source, 'markers',
                              'front_offset', positive=True))
    defaults_d = check_keys(body.get('camera_defaults', {}), _DEFAULT_KEYS, (), source,
                            'camera_defaults')
    defaults = {
        'width': as_int(defaults_d.get('width', 1024), source, 'camera_defaults', 'width',
                        minimum=1),
        'height': as_int(defaults_d.get('height', 768), source, 'camera_defaults', 'height',
                         minimum=1),
        'hfov_deg': as_float(defaults_d.get('hfov_deg', 45.0), source, 'camera_defaults',
                             'hfov_deg', positive=True, maximum=179.0),
        'vfov_deg': as_float(defaults_d.get('vfov_deg', 30.0), source, 'camera_defaults',
                             'vfov_deg', positive=True, maximum=179.0),
        'distortion': tuple(as_vector(defaults_d.get('distortion', [0.0] * 5), 5, source,
                                      'camera_defaults', 'distortion')),
    }
    entries = body['cameras']
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f'{where(source, TOP_KEY, "cameras")}: must be a non-empty list')
    cameras = []
    seen: set[int] = set()
    for index, entry in enumerate(entries):
        cam = _parse_camera(entry, defaults, source, index)
        if cam.camera_id in seen:
            raise ConfigError(f'{where(source, f"camera {cam.camera_id}", "id")}: duplicate '
                              f'camera id')
        seen.add(cam.camera_id)
        cameras.append(cam)
    return Site(cameras=tuple(cameras), markers=markers, route=route, frame_id=frame_id,
                source=source)


def load_site(path: str | Path) -> Site:
    """Load and validate a rig file; raises ConfigError naming file, camera and field."""
    return site_from_dict(load_yaml_mapping(path), source=str(path))


def site_to_dict(site: Site, *, explicit: bool = False) -> dict[str, Any]:
    """Inverse of ``site_from_dict`` (positions and quaternions written explicitly).

    ``explicit``: also every camera's cx, cy, distortion, width and height (a calibrated
    file states the whole camera model).
    """
    from scipy.spatial.transform import Rotation  # only for writing: not at every node start

    cams = []
    for cam in site.cameras:
        quat = Rotation.from_matrix(cam.rotation).as_quat()
        row = {'id': cam.camera_id,
               'position': [round(float(v), 6) for v in cam.position],
               'orientation_xyzw': [round(float(v), 9) for v in quat],
               'fx': round(cam.fx, 4), 'fy': round(cam.fy, 4)}
        if explicit:
            row.update({'cx': round(cam.cx, 4), 'cy': round(cam.cy, 4),
                        'distortion': [round(float(v), 8) for v in cam.distortion],
                        'width': cam.width, 'height': cam.height})
        cams.append(row)
    r = site.route
    return {TOP_KEY: {
        'frame_id': site.frame_id,
        'route': {'radius': r.radius, 'lap_period': r.lap_period,
                  'centre': [r.centre_x, r.centre_y], 'height': r.height,
                  'start_azimuth_deg': math.degrees(r.start_azimuth)},
        'markers': {'rear_separation': site.markers.rear_separation,
                    'front_offset': site.markers.front_offset},
        'cameras': cams}}
