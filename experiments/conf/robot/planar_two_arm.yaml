name: planar_two_arm   # wbc.robots.get_robot(name): 3 torso links + two 5-link arms, 13 DoF
