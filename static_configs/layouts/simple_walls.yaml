# Paper Fig. 1b: the open warehouse partitioned by two walls, each leaving a gap to pass.
name: simple_walls
description: warehouse partitioned by two walls with gaps
thickness: 1.0
walls:
  - [[-17, -50], [-17, 32]]   # left wall, gap at the top
  - [[17, -32], [17, 50]]     # right wall, gap at the bottom
