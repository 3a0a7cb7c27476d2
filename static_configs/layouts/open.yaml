# Paper Fig. 1a: a warehouse with open space. Only the outer walls (always present).
name: open
description: warehouse with open space (outer walls only)
thickness: 1.0
walls: []
