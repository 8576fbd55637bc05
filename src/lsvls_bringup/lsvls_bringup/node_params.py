"""Parameter tables of the lsvls_bringup nodes: bag player, bag recorder, visualisation
(ROS-free). Units in each row.
"""

from __future__ import annotations

from lsvls_core.params import ParamSpec, RIG_FILE

PLAYER_SPECS = (
    ParamSpec('bag_path', '', 'bag directory to play'),
    ParamSpec('time_scale', 1.0, 'playback time factor', '-', minimum=0.01, maximum=1000.0,
              aliases=('rate',)),
    ParamSpec('start_offset_s', 0.0, 'bag time skipped from the start', 's', minimum=0.0,
              aliases=('start_offset',)),
    ParamSpec('loop', False, 'restart at the end'),
    ParamSpec('topics', [''], 'topics to play; [""] plays all'),
    ParamSpec('publish_clock', False, 'publish /clock from the bag time'),
    ParamSpec('remap_prefix', '', 'prefix added to every played topic, e.g. /replay'),
    ParamSpec('exit_at_end', True, 'shut the node down when the bag is played (no loop)'),
    ParamSpec('wait_for_subscribers', 0, 'start only when every played topic has this many '
              'subscribers (or after wait_timeout_s)', '-', minimum=0, maximum=1000),
    ParamSpec('wait_timeout_s', 10.0, 'longest wait for subscribers', 's', minimum=0.0,
              aliases=('wait_timeout',)),
)

RECORDER_SPECS = (
    ParamSpec('bag_path', 'out/lsvls_bag', 'directory of the new bag (must not exist, unless '
              'split_if_exists)'),
    ParamSpec('split_if_exists', False, 'when bag_path exists (a restarted recorder), record '
              'into the next free split bag_path_1, bag_path_2, ...'),
    ParamSpec('topics', [''], 'topics to record; [""] records every topic discovered'),
    ParamSpec('exclude', ['/rosout', '/parameter_events'], 'topics never recorded'),
    ParamSpec('discovery_period_s', 0.2, 'how often the graph is searched for new topics', 's',
              minimum=0.01, maximum=10.0, aliases=('discovery_period',)),
    ParamSpec('poll_period_s', 0.05, 'how often the received messages are taken and written '
              '(each topic queues up to queue_depth messages in between)', 's',
              minimum=0.001, maximum=1.0, aliases=('poll_period',)),
    ParamSpec('queue_depth', 1000, 'messages kept per topic between two polls (a poll that '
              'finds a queue full is counted as full_takes)', minimum=10, maximum=100000),
    ParamSpec('flush_period_s', 0.25, 'bag flush period (crash safety)', 's', minimum=0.05,
              maximum=60.0, aliases=('flush_period',)),
)

VISUALIZATION_SPECS = (
    RIG_FILE,
    ParamSpec('publish_rate_hz', 2.0, 'MarkerArray rate', 'Hz', minimum=0.1, maximum=50.0,
              aliases=('publish_rate',)),
    ParamSpec('path_length', 2000, 'poses kept in /winder/path', '-', minimum=10,
              maximum=100000),
    ParamSpec('path_period_s', 0.1, 'time between two path samples', 's', minimum=0.0,
              maximum=10.0, aliases=('path_period',)),
)
