"""Self-configuring sleep/wake control of the IR camera network from the EKF prediction."""
