"""Names of the topics the simulator shares with the simulated drivers and the evaluation.

(docs/topics.md lists every topic of the graph with its type and QoS.)
"""

#: nav_msgs/Odometry, RELIABLE: the simulator's true pose and twist of the winder
GROUND_TRUTH_TOPIC = '/winder/ground_truth'

#: std_msgs/Bool, LATCHED: true while every IR marker of the winder is hidden (occluded or
#: switched off); the simulated drivers then see no blobs
MARKERS_HIDDEN_TOPIC = '/winder/markers_hidden'
