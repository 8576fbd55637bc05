"""Time synchronisation of free-running IR cameras and multi-view triangulation of the winder
markers into a pose.
"""
