# A layout no sweep trains on, for transfer tests (docs/COMMUNICATION.md): a warehouse
# with eight shelves in four rows; aisles between the rows, a cross-aisle down the
# middle and open ends at both sides.
name: warehouse_aisles
description: warehouse with four rows of shelves, aisles and a cross-aisle (8 walls)
thickness: 1.0
walls:
  - [[-36, 27], [-5, 27]]
  - [[5, 27], [36, 27]]
  - [[-36, 9], [-5, 9]]
  - [[5, 9], [36, 9]]
  - [[-36, -9], [-5, -9]]
  - [[5, -9], [36, -9]]
  - [[-36, -27], [-5, -27]]
  - [[5, -27], [36, -27]]
