"""System identification: fit the robot keys the paper does not give to a target rollout."""
