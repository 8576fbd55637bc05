"""16-state constant-jerk extended Kalman filter publishing the winder odometry on /winder/odom."""
