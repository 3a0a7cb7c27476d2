# Paper Fig. 1c: an office building, seven walls forming rooms and narrow corridors.
# A corridor runs across the middle (y in [-5, 5]); doors connect it to the rooms.
name: office
description: office building with rooms and narrow corridors (7 walls)
thickness: 1.0
walls:
  - [[-50, 5], [-22, 5]]      # corridor, north side, west of the north-west door
  - [[-12, 5], [50, 5]]       # corridor, north side, east of that door
  - [[-50, -5], [15, -5]]     # corridor, south side, west of the south door
  - [[25, -5], [50, -5]]      # corridor, south side, east of that door
  - [[2, 18], [2, 50]]        # splits the north rooms; a door near the corridor
  - [[-20, -17], [-20, -50]]  # splits the south-west room off; a door near the corridor
  - [[32, -5], [32, -36]]     # south-east room, open to the south
