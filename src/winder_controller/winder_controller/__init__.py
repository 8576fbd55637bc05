"""Route-following controller for the filament winder and a kinematic winder simulator with ground
truth.
"""
