# The office (paper Fig. 1c, office.yaml) with its two doors to the corridor: each closes
# for a quarter of every 1000 decisions (one episode), one after the other. The
# north-west door leads to both north rooms, the south door to every south room, so
# while a door is closed the rooms behind it are shut off; the walls are office.yaml's,
# plus the two door leaves (walls 7 and 8). Time is the world's decisions (docs/WORLD.md).
name: office_doors
description: office whose two corridor doors close and open (a quarter of each episode each)
thickness: 1.0
walls:
  - [[-50, 5], [-22, 5]]      # 0 corridor, north side, west of the north-west door
  - [[-12, 5], [50, 5]]       # 1 corridor, north side, east of that door
  - [[-50, -5], [15, -5]]     # 2 corridor, south side, west of the south door
  - [[25, -5], [50, -5]]      # 3 corridor, south side, east of that door
  - [[2, 18], [2, 50]]        # 4 splits the north rooms; a door near the corridor
  - [[-20, -17], [-20, -50]]  # 5 splits the south-west room off; a door near the corridor
  - [[32, -5], [32, -36]]     # 6 south-east room, open to the south
  - [[-22, 5], [-12, 5]]      # 7 the north-west door's leaf
  - [[15, -5], [25, -5]]      # 8 the south door's leaf
changes:
  doors:
    - wall: 7
      closed: [[250, 500]]    # decisions 250..499 of every 1000
      period: 1000
    - wall: 8
      closed: [[750, 1000]]   # decisions 750..999 of every 1000
      period: 1000
