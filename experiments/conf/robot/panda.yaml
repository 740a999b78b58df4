name: panda     # wbc.robots.get_robot(name): the Franka Panda on its table
