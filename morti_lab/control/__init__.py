"""Joint control (S14-S15) and the Controller that ties the CPG, the reflexes and the PID loops."""
