# Print what morti-lab made of the robot (robot=<name>): the leg map, signs, standing pose,
# masses and sizes (robot.json); nothing is simulated.
name: robot
