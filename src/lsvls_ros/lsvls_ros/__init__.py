"""Thin ROS 2 glue shared by the LSVLS nodes: QoS profiles, parameter declaration with
descriptors, diagnostics, message conversions, main() idiom.
"""
