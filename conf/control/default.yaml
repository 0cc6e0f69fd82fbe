control_hz: 500.0  # CPG and control loop rate, Hz
