name: planar    # wbc.robots.get_robot(name, **options): a 3-link planar arm
options:
  n_links: 3
