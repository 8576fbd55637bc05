"""ROS-free core of LSVLS: Wiimote IR camera model, rig and marker geometry, route, YAML
validation. Imports numpy/scipy/yaml only, never rclpy.
"""
