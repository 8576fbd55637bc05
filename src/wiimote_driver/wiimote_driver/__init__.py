"""Nintendo Wiimote IR camera driver node: publishes IR blob pixels, CameraInfo and diagnostics;
sim and HID (Bluetooth) backends.
"""
