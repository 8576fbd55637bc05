"""Bring-up of the whole LSVLS graph, rosbag2 recording and replay, offline evaluation and the
report against the paper; installs params/.
"""
