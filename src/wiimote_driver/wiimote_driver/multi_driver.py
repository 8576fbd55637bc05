r"""Many ``wiimote_driver`` nodes in one process, polled by one shared timer.

Each camera is still its own node ``/camera_NN/wiimote_driver`` with the same
topics, parameters and diagnostics as a stand-alone driver; only the process and
the poll timer are shared. This is for the simulated rig on a small machine: 16
separate driver processes cost 16 DDS participants and 16 executors. Run::

    python -m wiimote_driver.multi_driver --ros-args -p camera_ids:=[1,2,3,4] \
        --params-file params/wiimote_driver.yaml

``camera_ids`` empty (default) = every camera of the rig. Parameters of the
drivers come from the command line / params file (``/**/wiimote_driver``);
``camera_id`` is set per node.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter

from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from wiimote_driver.driver_node import WiimoteDriverNode
from wiimote_driver.params import DRIVER_SPECS, MULTI_DRIVER_SPECS

HOST_NAME = 'wiimote_drivers'
#: Parameter names of the drivers only and of the host only (both see every -p value).
_ONLY_DRIVER = tuple({s.name for s in DRIVER_SPECS} - {s.name for s in MULTI_DRIVER_SPECS})
_ONLY_HOST = tuple({s.name for s in MULTI_DRIVER_SPECS} - {s.name for s in DRIVER_SPECS})



class MultiDriverHost(Node):
    """Creates one WiimoteDriverNode per camera and polls them all from one timer."""

    def __init__(self) -> None:
        super().__init__(HOST_NAME)
        # the drivers' parameters (-p, /**) reach this host too, and its own reach them
        p = declare_parameters(self, MULTI_DRIVER_SPECS, ignore=_ONLY_DRIVER)
        site = load_rig_parameter(p['rig_file'])
        ids = [int(i) for i in p['camera_ids'] if int(i) != 0] or list(site.camera_ids)
        unknown = [i for i in ids if i not in site.camera_ids]
        if unknown or len(set(ids)) != len(ids):
            raise ParameterError(f"node {HOST_NAME!r}: parameter 'camera_ids': {ids} has "
                                 f'unknown or repeated ids (rig {site.source}: '
                                 f'{", ".join(str(i) for i in site.camera_ids)})')
        self.drivers: list[WiimoteDriverNode] = []
        try:
            for cid in ids:
                shared = self.drivers[0].truth_buffer if self.drivers else None
                node = WiimoteDriverNode(
                    namespace=f'/camera_{cid:02d}',
                    parameter_overrides=[Parameter('camera_id', Parameter.Type.INTEGER, cid),
                                         Parameter('rig_file', Parameter.Type.STRING,
                                                   p['rig_file'])],
                    own_poll_timer=False, shared_truth=shared,
                    foreign_parameters=_ONLY_HOST)
                self.drivers.append(node)
        except Exception:
            self.destroy_node()
            raise
        self.create_timer(1.0 / p['poll_rate_hz'], self.poll)
        self.get_logger().info(f'{len(self.drivers)} drivers: cameras '
                               f'{", ".join(str(i) for i in ids)}')

    @property
    def child_nodes(self) -> list[WiimoteDriverNode]:
        """The drivers: ``lsvls_ros.runner.run_node`` spins them with the host."""
        return list(self.drivers)

    def poll(self) -> None:
        """Poll every driver."""
        for node in self.drivers:
            node.poll()

    def destroy_node(self) -> None:
        """Destroy the drivers, then the host."""
        for node in self.drivers:
            node.destroy_node()
        self.drivers = []
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m wiimote_driver.multi_driver``."""
    return run_node(MultiDriverHost, executable='wiimote_multi_driver',
                    summary='\n\n'.join(__doc__.split('\n\n')[:3]),
                    specs=MULTI_DRIVER_SPECS, argv=argv)


if __name__ == '__main__':
    sys.exit(main())
