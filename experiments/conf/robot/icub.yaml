name: icub      # wbc.robots.get_robot(name): the iCub upper body (17 DoF), base fixed at the hip
